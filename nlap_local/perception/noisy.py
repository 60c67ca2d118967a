"""The noisy describer: seeded description errors (wrong names, jittered positions, missed objects) on any describer."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from nlap_local.perception.base import DescriberError, check_probability
from nlap_local.perception.confusion import confusable_shapes, confusable_textures
from nlap_local.perception.description import EpisodeDescription, ImageDescription, ObjectDescription, Point
from nlap_local.perception.space import in_space

if TYPE_CHECKING:
    from nlap_local.env.privileged import Privileged
    from nlap_local.env.view import EpisodeView
    from nlap_local.perception.base import Describer

NOISE_TAG = 0x2015E  # mixed with the seed, so the errors never share a stream with the listing order
DRAWS_PER_OBJECT = 9  # texture?, which texture, shape?, which shape, dropped?, jitter x, jitter y, rotation (2)


@dataclass(frozen=True)
class Noisy:
    """Wraps the describer `base` and, per object, independently: names a wrong texture (`p_texture`) or
    shape (`p_shape`) drawn from the confusable ones, moves its position by Gaussian noise of `sigma`
    LLM-space units per axis (8 units = one front-image pixel), turns a reported rotation by Gaussian
    noise of `sigma_rotation` degrees, or, in scene images, drops it (`p_drop`).

    Every object consumes the same draws whatever the probabilities, so raising one probability changes
    only the errors of that kind (common random numbers: conditions are compared on the same luck).
    """

    base: str = "ground_truth"
    p_texture: float = 0.0
    p_shape: float = 0.0
    sigma: float = 0.0
    p_drop: float = 0.0
    sigma_rotation: float = 0.0

    def __post_init__(self) -> None:
        for key in ("p_texture", "p_shape", "p_drop"):
            check_probability("noisy", key, getattr(self, key))
        for key in ("sigma", "sigma_rotation"):
            if not getattr(self, key) >= 0:
                raise DescriberError(f"Option '{key}' of the 'noisy' describer must be >= 0, not {getattr(self, key)}.")
        if self.base == "noisy":
            raise DescriberError("The 'noisy' describer cannot wrap itself; raise its probabilities instead.")

    @property
    def needs_privileged(self) -> bool:
        """Whatever the base describer needs (passed through untouched)."""
        return self.base_describer().needs_privileged

    def base_describer(self) -> Describer:
        from nlap_local.perception import describer

        return describer(self.base)

    def describe(self, view: EpisodeView, seed: int, privileged: Privileged | None = None) -> EpisodeDescription:
        """The base describer's description of the episode with errors drawn from `seed`."""
        clean = self.base_describer().describe(view, seed, privileged)
        return self.corrupt(clean, noise_rng(seed))

    def corrupt(self, clean: EpisodeDescription, rng: np.random.Generator) -> EpisodeDescription:
        """`clean` with errors drawn from `rng`; the survivors are renumbered in order, side maps kept."""
        kept: list[tuple[ImageDescription, list[ObjectDescription]]] = []
        for image in (*clean.prompt_images, clean.environment):
            objects = []
            for obj in image.objects:
                noisy = self.corrupt_object(obj, rng.random(DRAWS_PER_OBJECT), image.kind == "scene")
                if noisy is not None:
                    objects.append(noisy)
            kept.append((image, objects))
        return renumber(clean, kept)

    def corrupt_object(self, obj: ObjectDescription, draws: np.ndarray, droppable: bool) -> ObjectDescription | None:
        """One object under DRAWS_PER_OBJECT uniform draws: None when dropped."""
        if droppable and draws[4] < self.p_drop:
            return None
        texture, shape = obj.texture, obj.shape
        if draws[0] < self.p_texture:
            texture = pick(confusable_textures(obj.texture), draws[1])
        if draws[2] < self.p_shape:
            shape = pick(confusable_shapes(obj.shape), draws[3])
        position = obj.position
        if position is not None and self.sigma > 0:
            dx, dy = (self.sigma * float(v) for v in _normal(draws[5:7]))
            position = Point(*in_space(position.x + dx, position.y + dy))
        rotation = obj.rotation
        if rotation is not None and self.sigma_rotation > 0:
            rotation = round(rotation + self.sigma_rotation * float(_normal(draws[7:9])[0])) % 360
        return dataclasses.replace(obj, texture=texture, shape=shape, position=position, rotation=rotation)


def noise_rng(seed: int) -> np.random.Generator:
    """The noise stream for `seed`."""
    return np.random.default_rng([seed, NOISE_TAG])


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
