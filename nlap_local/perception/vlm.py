"""The vlm describer: a vision-language model names each segmented object's shape and texture in the kit's vocabulary."""

from __future__ import annotations

import io
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, Any

from nlap_local.core.paths import data_dir
from nlap_local.env.view import ARRANGEMENT, FRONT_VIEW, TOP_VIEW
from nlap_local.perception.base import DescriberError
from nlap_local.perception.crops import object_picture, segments
from nlap_local.perception.description import EpisodeDescription, ImageDescription, ObjectDescription
from nlap_local.perception.segments import Numbering, describe_pictures, listing_order, mask_of, period_of
from nlap_local.sim.vocab import EXTRA_TEXTURES, SHAPES, TEXTURES

if TYPE_CHECKING:
    import numpy as np

    from nlap_local.backends.constraint import OutputConstraint
    from nlap_local.backends.protocol import Backend, GenerationRequest
    from nlap_local.env.view import CameraImage, EpisodeView

NOT_AN_OBJECT = "(none)"  # the shape a model answers for a segment that is no object (the robot, a shadow)
FLOOR_SHARE = 0.75  # a segment whose box spans this share of a picture's width or height is the table or the floor
QUESTION = "describer_vlm.j2"  # in prompts/, declared in prompts/templates.toml
MODEL_SPELLINGS = ("a server model (openai:http://HOST:PORT/v1#NAME, llama-server/NAME, ollama/NAME, vllm/NAME, "
                   "lmstudio/NAME) or a Hugging Face image-text-to-text folder (PATH)")


def answer_schema(with_rotation: bool) -> dict[str, Any]:
    """The JSON Schema a model's answer must satisfy: one shape and one texture of the kit's vocabulary, and
    the rotation in degrees where the task needs it. Grammar-constrained backends can write nothing else."""
    properties: dict[str, Any] = {
        "shape": {"enum": [*SHAPES, NOT_AN_OBJECT]},
        "texture": {"enum": [*TEXTURES, *EXTRA_TEXTURES]},
    }
    if with_rotation:
        properties["rotation"] = {"type": "integer", "minimum": 0, "maximum": 359}
    return {"type": "object", "properties": properties, "required": list(properties), "additionalProperties": False}


@cache
def answer_constraint(with_rotation: bool) -> OutputConstraint:
    """`answer_schema` as an output constraint, checked against the meta-schema once, not once per object."""
    from nlap_local.backends.constraint import OutputConstraint

    return OutputConstraint.from_schema(answer_schema(with_rotation), name="object")


@dataclass(frozen=True)
class Vlm:
    """A vision-language model reads each segmented object: for every segment of a picture's front view (the
    table and the floor left out by their size) it is shown the object cut out on white, `side` pixels square
    (and, where rotations are read, the top view's cut-out too), and answers its shape, texture and rotation
    as JSON constrained to the kit's vocabulary (`answer_schema`). Segments it calls "(none)" are left out;
    centre and size come from the front mask, as ground truth's.

    `model` names the VLM: a server model over HTTP (llama.cpp's server with a multimodal projector, vLLM,
    Ollama, LM Studio) or a local transformers image-text-to-text folder. Greedy decoding: the same model
    gives the same text. `rotation` as ground truth's (None: where the task needs it). `parallel` questions
    are in flight at once over HTTP (a server with as many slots answers them together).
    """

    model: str = ""
    rotation: bool | None = None
    side: int = 64
    cutout: bool = True
    max_tokens: int = 64
    parallel: int = 1

    def __post_init__(self) -> None:
        if not 8 <= self.side <= 1024:
            raise DescriberError(f"Option 'side' of the 'vlm' describer must be 8-1024 pixels, not {self.side}.")
        if self.max_tokens < 8:
            raise DescriberError(f"Option 'max_tokens' of the 'vlm' describer must be >= 8, not {self.max_tokens}.")
        if not 1 <= self.parallel <= 64:
            raise DescriberError(f"Option 'parallel' of the 'vlm' describer must be 1-64, not {self.parallel}.")

    @property
    def needs_privileged(self) -> bool:
        return False

    def provenance(self) -> dict[str, object]:
        """What answered: the model's canonical reference, its weights' sha256 (files) or the server's listing."""
        from nlap_local.backends.modelref import resolve_model

        entry = resolve_model(self._model())
        served = (entry.origin or {}).get("served")
        return {"model": entry.ref, "model_sha256": entry.sha256, **({"served": served} if served else {})}

    def describe(self, view: EpisodeView, seed: int, privileged: object = None) -> EpisodeDescription:
        """`seed` and `privileged` are unused: the listing order comes from the episode's seed, names from pixels."""
        backend = vision_backend(self._model(), self.parallel)

        def read(name: str, kind: str, views: Mapping[str, CameraImage], ids: Numbering, rng: np.random.Generator,
                 *, with_yaw: bool, scene_bodies: bool, role: str) -> ImageDescription:
            return self.read_image(backend, name, kind, views, ids, rng, with_yaw, scene_bodies=scene_bodies,
                                   role=role)

        with_yaw = view.facts.rotates if self.rotation is None else self.rotation
        return describe_pictures(view, read, with_yaw=with_yaw, cameras=(FRONT_VIEW, TOP_VIEW))

    def _model(self) -> str:
        if not self.model.strip():
            raise DescriberError("The 'vlm' describer needs a model: vlm:model=REF.",
                                 hint=f"REF is {MODEL_SPELLINGS}; docs/describers.md says how to serve one.")
        return self.model.strip()

    def read_image(self, backend: Backend, name: str, kind: str, views: Mapping[str, CameraImage], ids: Numbering,
                   rng: np.random.Generator, with_yaw: bool, *, scene_bodies: bool, role: str = ARRANGEMENT
                   ) -> ImageDescription:
        """One picture: each object segment asked about (several at once where the backend serves them so)."""
        from nlap_local.backends.protocol import stream_completions

        front, top = views[FRONT_VIEW], views.get(TOP_VIEW)
        bodies = [b for b in segments(front) if not _floor_or_table(front, b)]
        requests = [self.request(front, top if with_yaw else None, body, with_yaw) for body in bodies]
        answers: dict[int, dict[str, Any]] = {}
        for index, completion in stream_completions(backend, requests):
            answers[index] = _answer(completion, backend, name, with_yaw)
        found = [(body, answers[i]) for i, body in enumerate(bodies) if answers[i]["shape"] != NOT_AN_OBJECT]
        objects = []
        for index in listing_order(kind, len(found), rng):
            body, answer = found[index]
            mask = mask_of(front.segm, body)
            assert mask is not None  # every body comes from this segmentation
            rotation = _folded(answer["shape"], answer["rotation"]) if with_yaw else None
            objects.append(ObjectDescription(ids.take(None, body if scene_bodies else None), answer["shape"],
                                             answer["texture"], mask.position if kind == "scene" else None,
                                             mask.size, rotation))
        return ImageDescription(name, kind, tuple(objects), role)

    def request(self, front: CameraImage, top: CameraImage | None, body: int, with_yaw: bool) -> GenerationRequest:
        """The question about one segment: its cut-out picture(s), then the text, answered as `answer_schema`."""
        from nlap_local.backends.protocol import GenerationRequest, ImagePart, Message, Sampling, TextPart

        pictures = [object_picture(front, body, self.side, cutout=self.cutout)]
        if top is not None:
            pictures.append(object_picture(top, body, self.side, cutout=self.cutout))
        parts: list[ImagePart | TextPart] = [ImagePart(png_bytes(p)) for p in pictures if p is not None]
        parts.append(TextPart(question(len(parts) > 1, with_yaw)))
        return GenerationRequest((Message("user", tuple(parts)),), answer_constraint(with_yaw),
                                 Sampling(max_tokens=self.max_tokens))


def _floor_or_table(image: CameraImage, body: int) -> bool:
    mask = mask_of(image.segm, body)
    if mask is None:
        return True
    height, width = image.segm.shape
    return (mask.cols[1] - mask.cols[0] + 1 >= FLOOR_SHARE * width
            or mask.rows[1] - mask.rows[0] + 1 >= FLOOR_SHARE * height)


def _answer(completion: Any, backend: Backend, picture: str, with_yaw: bool) -> dict[str, Any]:
    if isinstance(completion, Exception):
        raise DescriberError(f"The 'vlm' describer's model failed on a segment of {picture}: {completion}") from completion
    if completion.parsed is None:
        raise DescriberError(
            f"The 'vlm' describer's model ({backend.model_id}) answered a segment of {picture} with something that "
            f"is not a description: {completion.text[:200]!r} ({completion.validation_error}).",
            hint="Use a server dialect that enforces the schema (json_schema or gbnf), or raise max_tokens.")
    value: dict[str, Any] = completion.parsed.value
    return {"shape": value["shape"], "texture": value["texture"], "rotation": value.get("rotation", 0)}


def _folded(shape: str, degrees: int) -> int:
    """The answer folded as ground truth folds rotations: into the shape's period (0 where it has none)."""
    period = period_of(shape) if shape in SHAPES else 360
    return 0 if period == 0 else int(degrees) % period


def png_bytes(rgb: np.ndarray) -> bytes:
    """`rgb` (H, W, 3) uint8 as PNG bytes, the same bytes for the same pixels."""
    from PIL import Image

    out = io.BytesIO()
    Image.fromarray(rgb).save(out, format="PNG", compress_level=6)
    return out.getvalue()


@cache
def question(two_views: bool, with_rotation: bool) -> str:
    """The text asked with each object's pictures (prompts/describer_vlm.j2)."""
    import jinja2

    source = (data_dir("prompts") / QUESTION).read_text(encoding="utf-8")
    env = jinja2.Environment(undefined=jinja2.StrictUndefined, autoescape=False, keep_trailing_newline=False)
    return env.from_string(source).render(two_views=two_views, with_rotation=with_rotation).strip()


@cache
def vision_backend(model: str, parallel: int = 1) -> Backend:
    """The backend that answers for `model`, loaded once per process and checked to take pictures."""
    from nlap_local.backends.factory import load_vision_backend
    from nlap_local.backends.options import LocalOptions

    backend = load_vision_backend(model, options=LocalOptions(sequences=parallel))
    if not backend.capabilities.images:
        raise DescriberError(f"The backend for {model} ({backend.name}) takes no pictures.")
    return backend
