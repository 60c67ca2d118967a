"""The noisy describer: seeded description errors (wrong names, jittered positions, missed objects) on any describer."""

from __future__ import annotations

import dataclasses
import zlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from nlap_local.perception.base import DescriberError, check_probability
from nlap_local.perception.confusion import confusable_shapes, confusable_textures
from nlap_local.perception.description import EpisodeDescription, ImageDescription, ObjectDescription, Point
from nlap_local.perception.error_model import load_preset, preset_sha256
from nlap_local.perception.segments import period_of
from nlap_local.perception.space import in_space

if TYPE_CHECKING:
    from nlap_local.env.privileged import Privileged
    from nlap_local.env.view import EpisodeView
    from nlap_local.perception.base import Describer

NOISE_STREAM = 2  # 2: the stream mixes in task and level (1 drew one stream per seed for every task)
NOISE_TAG = 0x2015E  # mixed with the seed, so the errors never share a stream with the listing order
DRAWS_PER_OBJECT = 9  # texture?, which texture, shape?, which shape, dropped?, jitter x, jitter y, rotation (2)


@dataclass(frozen=True)
class Noisy:
    """Wraps the describer `base` and, per object, independently: names a wrong texture (`p_texture`) or
    shape (`p_shape`) drawn from the confusable ones, moves its position by Gaussian noise of `sigma`
    LLM-space units per axis (8 units = one front-image pixel), turns a reported rotation by Gaussian
    noise of `sigma_rotation` degrees, or, in scene images, drops it (`p_drop`).

    `preset` instead draws names, rotations and misses as a real describer makes them: per true name, the
    error rate and wrong readings measured for that describer (`preset=learned`: the learned describer's on
    held-out renders, perception/presets/). It leaves `p_texture`, `p_shape`, `sigma_rotation` and `p_drop`
    to the preset; `sigma` still adds position jitter.

    Every object consumes the same draws whatever the probabilities, so raising one probability changes
    only the errors of that kind (common random numbers: conditions are compared on the same luck).
    """

    base: str = "ground_truth"
    p_texture: float = 0.0
    p_shape: float = 0.0
    sigma: float = 0.0
    p_drop: float = 0.0
    sigma_rotation: float = 0.0
    preset: str = ""

    def __post_init__(self) -> None:
        for key in ("p_texture", "p_shape", "p_drop"):
            check_probability("noisy", key, getattr(self, key))
        for key in ("sigma", "sigma_rotation"):
            if not getattr(self, key) >= 0:
                raise DescriberError(f"Option '{key}' of the 'noisy' describer must be >= 0, not {getattr(self, key)}.")
        if self.base == "noisy":
            raise DescriberError("The 'noisy' describer cannot wrap itself; raise its probabilities instead.")
        if self.preset:
            load_preset(self.preset)
            fixed = [key for key in ("p_texture", "p_shape", "sigma_rotation", "p_drop") if getattr(self, key)]
            if fixed:
                raise DescriberError(f"Preset {self.preset!r} of the 'noisy' describer sets its own "
                                     f"{', '.join(fixed)}; give either the preset or the options.")

    @property
    def needs_privileged(self) -> bool:
        """Whatever the base describer needs (passed through untouched)."""
        return self.base_describer().needs_privileged

    def provenance(self) -> dict[str, object]:
        """What decides the errors beyond the options: the stream's version, the preset's file, the base's own."""
        out: dict[str, object] = {"noise_stream": NOISE_STREAM}
        if self.preset:
            out["preset_sha256"] = preset_sha256(self.preset)
        base = getattr(self.base_describer(), "provenance", None)
        if callable(base):
            out["base"] = base()
        return out

    def base_describer(self) -> Describer:
        from nlap_local.perception import describer

        return describer(self.base)

    def describe(self, view: EpisodeView, seed: int, privileged: Privileged | None = None) -> EpisodeDescription:
        """The base describer's description of the episode with errors drawn from `seed`."""
        clean = self.base_describer().describe(view, seed, privileged)
        return self.corrupt(clean, noise_rng(seed, view.task, view.level))

    def corrupt(self, clean: EpisodeDescription, rng: np.random.Generator) -> EpisodeDescription:
        """`clean` with errors drawn from `rng`; the survivors are renumbered in order, side maps kept."""
        kept: list[tuple[ImageDescription, list[ObjectDescription]]] = []
        for image in (*clean.prompt_images, clean.environment):
            objects = []
            for obj in image.objects:
                noisy = self.corrupt_object(obj, rng.random(DRAWS_PER_OBJECT), image.kind == "scene",
                                            workspace=image is clean.environment)
                if noisy is not None:
                    objects.append(noisy)
            kept.append((image, objects))
        return renumber(clean, kept)

    def corrupt_object(self, obj: ObjectDescription, draws: np.ndarray, droppable: bool, *,
                       workspace: bool = False) -> ObjectDescription | None:
        """One object (of the workspace, or of a prompt picture) under DRAWS_PER_OBJECT uniform draws: None when
        dropped."""
        if self.preset:
            return self.corrupt_as_preset(obj, draws, droppable, workspace)
        if droppable and draws[4] < self.p_drop:
            return None
        texture, shape = obj.texture, obj.shape
        if draws[0] < self.p_texture:
            texture = pick(confusable_textures(obj.texture), draws[1])
        if draws[2] < self.p_shape:
            shape = pick(confusable_shapes(obj.shape), draws[3])
        return dataclasses.replace(obj, texture=texture, shape=shape, position=self.jitter(obj.position, draws),
                                   rotation=self.turn(obj.rotation, draws))

    def corrupt_as_preset(self, obj: ObjectDescription, draws: np.ndarray, droppable: bool,
                          workspace: bool) -> ObjectDescription | None:
        """One object under the same draws, its errors as the preset's describer makes them there."""
        preset = load_preset(self.preset)
        model = preset.workspace if workspace else preset.prompt
        if droppable and draws[4] < model.p_missed:
            return None
        texture, shape = obj.texture, obj.shape
        if draws[0] < model.textures.error_rate(obj.texture):
            texture = model.textures.misread(obj.texture, draws[1], confusable_textures(obj.texture))
        if draws[2] < model.shapes.error_rate(obj.shape):
            shape = model.shapes.misread(obj.shape, draws[3], confusable_shapes(obj.shape))
        rotation = obj.rotation
        if rotation is not None:
            rotation = model.rotation.turn(obj.shape, rotation, period_of(obj.shape), float(draws[7]), float(draws[8]))
        return dataclasses.replace(obj, texture=texture, shape=shape, position=self.jitter(obj.position, draws),
                                   rotation=rotation)

    def jitter(self, position: Point | None, draws: np.ndarray) -> Point | None:
        """`position` moved by Gaussian noise of `sigma` per axis, clipped to the space."""
        if position is None or self.sigma <= 0:
            return position
        dx, dy = (self.sigma * float(v) for v in _normal(draws[5:7]))
        return Point(*in_space(position.x + dx, position.y + dy))

    def turn(self, rotation: int | None, draws: np.ndarray) -> int | None:
        """A reported rotation turned by Gaussian noise of `sigma_rotation` degrees."""
        if rotation is None or self.sigma_rotation <= 0:
            return rotation
        return round(rotation + self.sigma_rotation * float(_normal(draws[7:9])[0])) % 360


def noise_rng(seed: int, task: str = "", level: str = "") -> np.random.Generator:
    """The noise stream for `seed` in one task at one level: the same seed in another task or level draws other
    errors, so a sweep's episodes err independently (they shared one stream per seed, which made every task's
    first object wrong together)."""
    return np.random.default_rng([seed, NOISE_TAG, zlib.crc32(f"{task}/{level}".encode())])


def pick(choices: tuple[str, ...], u: float) -> str:
    """The choice a uniform draw u in [0, 1) lands on."""
    return choices[min(int(u * len(choices)), len(choices) - 1)]


def _normal(u: np.ndarray) -> np.ndarray:
    """Two standard normals from two uniforms (Box-Muller), so jitter costs a fixed number of draws."""
    radius = np.sqrt(-2.0 * np.log1p(-u[0]))
    return np.array([radius * np.cos(2 * np.pi * u[1]), radius * np.sin(2 * np.pi * u[1])])


def renumber(clean: EpisodeDescription,
             kept: list[tuple[ImageDescription, list[ObjectDescription]]]) -> EpisodeDescription:
    """Ids in listing order over the surviving objects, from the base's first id, side maps carried over."""
    new_id = clean.objects[0].id - 1 if clean.objects else 0
    images, to_body, to_key = [], {}, {}
    for image, objects in kept:
        renamed = []
        for obj in objects:
            new_id += 1
            renamed.append(dataclasses.replace(obj, id=new_id))
            if obj.id in clean.id_to_segm:
                to_body[new_id] = clean.id_to_segm[obj.id]
            if obj.id in clean.id_to_key:
                to_key[new_id] = clean.id_to_key[obj.id]
        images.append(dataclasses.replace(image, objects=tuple(renamed)))
    return EpisodeDescription(clean.prompt, tuple(images[:-1]), images[-1], to_body, to_key)
