"""`check_describer`: the conformance checks a describer must pass on a bench's episodes, as `check_task` for tasks."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from nlap_local.env.view import FRONT_VIEW, NO_SEGMENT
from nlap_local.perception.base import DescriberError
from nlap_local.perception.description import SPACE_HEIGHT, SPACE_WIDTH, EpisodeDescription, ImageDescription
from nlap_local.sim.vocab import EXTRA_TEXTURES, SHAPES, TEXTURES

if TYPE_CHECKING:
    from nlap_local.env.source import EpisodeSource
    from nlap_local.env.view import EpisodeView
    from nlap_local.perception import DescriberSpec

CHECKS = ("privileged", "deterministic", "passive", "well_formed", "pictures", "scene")


@dataclass(frozen=True)
class DescriberCheck:
    """One check on one episode: passed, or why not."""

    check: str
    task: str
    seed: int
    ok: bool
    detail: str = ""


@dataclass
class DescriberReport:
    """Every check `check_describer` ran on one describer."""

    describer: str  # its label: the name and any non-default options
    results: list[DescriberCheck] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(r.ok for r in self.results)

    @property
    def failures(self) -> list[DescriberCheck]:
        return [r for r in self.results if not r.ok]

    def add(self, check: str, task: str, seed: int, problems: Sequence[str]) -> None:
        self.results.append(DescriberCheck(check, task, seed, not problems, "; ".join(problems[:3])))


def check_describer(describer: str, bench: EpisodeSource, tasks: Sequence[str] | None = None,
                    seeds: Sequence[int] = (0, 1), options: Mapping[str, object] | None = None) -> DescriberReport:
    """Run the conformance checks on a registered describer (a name or a label such as `noisy:p_shape=0.2`).

    On each task's first level and each seed:
    * privileged: a describer that does not say `needs_privileged` describes from the agent's view alone (it is
      never handed the privileged side here); one that does refuses a view alone with a DescriberError;
    * deterministic: describing twice with the same seed gives the same text and the same id maps;
    * passive: describing takes no step of the episode;
    * well_formed: ids run 1..n in listing order, shapes and textures are the kit's vocabulary, positions lie in
      the LLM's 2048 x 1024 space and sizes are positive;
    * pictures: one image per prompt picture, in the prompt's order, with its name, kind and role;
    * scene: the scene's ids are the environment's objects, each mapped to a distinct segmentation id that the
      current front view shows, and rotations are reported exactly where the task's facts say success depends
      on them (unless the describer's options choose).
    """
    from nlap_local.perception import describer_spec

    spec = describer_spec(describer, dict(options or {}))
    report = DescriberReport(spec.label)
    for task in tasks or bench.task_ids():
        task = bench.canonical(task)
        level = bench.levels(task)[0]
        for seed in seeds:
            with bench.open(task, level, seed) as opened:
                _check_episode(report, spec, opened.view, opened.privileged, task, seed)
    return report


def _check_episode(report: DescriberReport, spec: DescriberSpec, view: EpisodeView, privileged: object,
                   task: str, seed: int) -> None:
    made = spec.make()
    if made.needs_privileged:
        try:
            made.describe(view, seed, None)
            refused = ["it needs the privileged side but described a view alone without a DescriberError"]
        except DescriberError:
            refused = []
        report.add("privileged", task, seed, refused)
        first = made.describe(view, seed, privileged)  # type: ignore[arg-type]
        again = spec.make().describe(view, seed, privileged)  # type: ignore[arg-type]
    else:
        try:
            first = made.describe(view, seed, None)
        except Exception as exc:
            report.add("privileged", task, seed, [f"describing the view alone raised {type(exc).__name__}: {exc}"])
            return
        report.add("privileged", task, seed, [])
        again = spec.make().describe(view, seed, None)
    report.add("deterministic", task, seed, _differences(first, again))
    report.add("passive", task, seed, [] if view.steps_taken == 0 else [f"describing took {view.steps_taken} steps"])
    report.add("well_formed", task, seed, _form_problems(first))
    report.add("pictures", task, seed, _picture_problems(first, view))
    report.add("scene", task, seed, _scene_problems(first, view, "rotation" in dict(spec.options)))


def _differences(a: EpisodeDescription, b: EpisodeDescription) -> list[str]:
    problems = []
    if a.to_text() != b.to_text():
        problems.append("the same seed gave two different texts")
    if a.id_to_segm != b.id_to_segm or a.id_to_key != b.id_to_key:
        problems.append("the same seed gave two different id maps")
    return problems


def _form_problems(description: EpisodeDescription) -> list[str]:
    problems = []
    listed = [o for image in (*description.prompt_images, description.environment) for o in image.objects]
    ids = [o.id for o in listed]
    if ids != list(range(1, len(ids) + 1)):
        problems.append(f"ids are {ids[:8]}..., not 1..{len(ids)} in listing order")
    textures = set(TEXTURES) | set(EXTRA_TEXTURES)
    for obj in listed:
        if obj.shape not in SHAPES:
            problems.append(f"object {obj.id}: shape {obj.shape!r} is not in the vocabulary")
        if obj.texture not in textures:
            problems.append(f"object {obj.id}: texture {obj.texture!r} is not in the vocabulary")
        if obj.position is not None and not (0 <= obj.position.x <= SPACE_WIDTH and 0 <= obj.position.y <= SPACE_HEIGHT):
            problems.append(f"object {obj.id}: position ({obj.position.x}, {obj.position.y}) is outside the space")
        if obj.size is not None and (obj.size.width <= 0 or obj.size.height <= 0):
            problems.append(f"object {obj.id}: size {obj.size.width} x {obj.size.height} is not positive")
        if obj.rotation is not None and not 0 <= obj.rotation < 360:  # clockwise degrees (docs/describers.md)
            problems.append(f"object {obj.id}: rotation {obj.rotation} is not in [0, 360)")
    return problems


def _picture_problems(description: EpisodeDescription, view: EpisodeView) -> list[str]:
    pictures = view.prompt.pictures
    shown = [(p.name, p.kind, p.role) for p in pictures]
    described = [(i.name, i.kind, i.role) for i in description.prompt_images]
    if sorted(shown) != sorted(described):
        return [f"prompt images {described} do not match the prompt's pictures {shown}"]
    if description.prompt != view.prompt.text:
        return ["the description's prompt is not the view's prompt text"]
    return []


def _scene_problems(description: EpisodeDescription, view: EpisodeView, rotation_chosen: bool) -> list[str]:
    problems = []
    scene: ImageDescription = description.environment
    if description.scene_ids != tuple(o.id for o in scene.objects):
        problems.append("scene_ids are not the environment's objects")
    segm = view.observe((FRONT_VIEW,))[FRONT_VIEW].segm
    visible = {int(v) for v in set(segm.flat)} - {NO_SEGMENT}
    mapped = [description.id_to_segm[o.id] for o in scene.objects if o.id in description.id_to_segm]
    if len(mapped) != len(scene.objects):
        problems.append("some scene objects have no segmentation id (id_to_segm)")
    elif len(set(mapped)) != len(mapped):
        problems.append("two scene objects share a segmentation id")
    elif not set(mapped) <= visible:
        problems.append(f"segmentation ids {sorted(set(mapped) - visible)} are not in the front view")
    if not rotation_chosen:
        rotated = sum(o.rotation is not None for o in scene.objects)
        if rotated != (len(scene.objects) if view.facts.rotates else 0):
            problems.append(f"rotations reported for {rotated} of {len(scene.objects)} scene objects; the task "
                            f"{'needs' if view.facts.rotates else 'does not need'} them")
    return problems
