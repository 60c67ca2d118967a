"""Prompt assembly (spec 4.1): text placeholders are filled in, image placeholders stay as `{name}` tokens."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from nlap_local.sim.vocab import GRAY
from nlap_local.tasks.placement import rest_z
from nlap_local.tasks.spec import PLACEHOLDER, ObjectSpec, Prompt, PromptAsset, TablePose

OBJECT_IMAGE_POSE = TablePose(0.5, 0.0, 0.0, 1.5707963267948966)


class PromptError(ValueError):
    """A template and its fillers do not match (a task bug, caught by the conformance tests)."""


def object_image(name: str, obj: ObjectSpec, *, gray: bool = False, scale: float = 1.0) -> PromptAsset:
    """An object placeholder showing `obj` alone, in its own texture or in neutral grey."""
    sx, sy, sz = obj.scale
    shown = ObjectSpec(obj.key, obj.shape, GRAY if gray else obj.texture, OBJECT_IMAGE_POSE, obj.size, obj.fixed,
                       (sx * scale, sy * scale, sz * scale))
    return PromptAsset(name, "object", (shown,))


def scene_image(name: str, objects: Sequence[ObjectSpec]) -> PromptAsset:
    """A scene placeholder: the objects on the table at exactly their poses."""
    return PromptAsset(name, "scene", tuple(objects))


def fill(template: str, words: Mapping[str, str], images: Sequence[PromptAsset]) -> Prompt:
    """Replace every text placeholder by its word; keep image placeholders; check that both sets match."""
    names = set(PLACEHOLDER.findall(template))
    image_names = {a.name for a in images}
    if len(image_names) != len(images):
        raise PromptError(f"duplicate image placeholders in {sorted(a.name for a in images)}")
    if image_names & set(words):
        raise PromptError(f"placeholders both text and image: {sorted(image_names & set(words))}")
    if names != image_names | set(words):
        raise PromptError(f"template placeholders {sorted(names)} != fillers {sorted(image_names | set(words))}")
    text = PLACEHOLDER.sub(lambda m: words.get(m.group(1), m.group(0)), template)
    left = set(PLACEHOLDER.findall(text))
    if left != image_names:
        raise PromptError(f"text fillers introduced placeholders: {sorted(left - image_names)}")
    order = {n: i for i, n in enumerate(PLACEHOLDER.findall(text))}
    return Prompt(template, text, tuple(sorted(images, key=lambda a: order[a.name])))


def resting(obj: ObjectSpec, key: str | None = None, *, x: float | None = None, y: float | None = None,
            yaw: float | None = None, level: int = 0) -> ObjectSpec:
    """A copy of `obj` for a scene image, resting on the table (or `level` objects up a stack).

    Scenes are drawn without physics; the original drew them at the spawn height (floating, spec 9.14),
    we put them where they would come to rest.
    """
    z = rest_z(obj.shape, obj.scale, level)
    pose = TablePose(obj.pose.x if x is None else x, obj.pose.y if y is None else y, z,
                obj.pose.yaw if yaw is None else yaw)
    return ObjectSpec(key or obj.key, obj.shape, obj.texture, pose, obj.size, obj.fixed, obj.scale)
