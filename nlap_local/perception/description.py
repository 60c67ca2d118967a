"""Object and episode descriptions: the text the planner reads instead of pixels (plain data)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

from nlap_local.env.view import ARRANGEMENT

# The LLM's coordinate space: the 256 x 128 front image scaled by 8, y pointing up.
SPACE_WIDTH = 2048
SPACE_HEIGHT = 1024


@dataclass(frozen=True)
class Point:
    """A position in the LLM's space: x 0-2048 left to right, y 0-1024 bottom to top."""

    x: int
    y: int


@dataclass(frozen=True)
class Extent:
    """Width and height of an object in the same units as Point."""

    width: int
    height: int


@dataclass(frozen=True)
class ObjectDescription:
    """One object as a describer reports it; prompt-image objects carry no position."""

    id: int
    shape: str
    texture: str
    position: Point | None = None
    size: Extent | None = None
    rotation: int | None = None  # yaw in degrees, only for tasks that need it

    def to_dict(self) -> dict[str, object]:
        """Field order is fixed: the rendered text must be stable byte for byte."""
        data: dict[str, object] = {"id": self.id, "shape": self.shape, "texture": self.texture}
        if self.position is not None:
            data["center_position"] = {"x": self.position.x, "y": self.position.y}
        if self.size is not None:
            data["size"] = {"width": self.size.width, "height": self.size.height}
        if self.rotation is not None:
            data["rotation"] = self.rotation
        return data

    def to_text(self) -> str:
        return json.dumps(self.to_dict(), ensure_ascii=False, separators=(", ", ": "))


@dataclass(frozen=True)
class ImageDescription:
    """What one image shows: a prompt object image, a prompt scene or frame, or the current scene."""

    name: str  # the placeholder name ("dragged_obj_1", "scene", "frame_0") or "environment"
    kind: str  # "object" | "scene"
    objects: tuple[ObjectDescription, ...]
    role: str = ARRANGEMENT  # what a prompt picture is for (env.view.ROLES); never shown to the LLM

    def to_dict(self) -> dict[str, object]:
        return {"name": self.name, "kind": self.kind, "objects": [obj.to_dict() for obj in self.objects]}

    def to_text(self) -> str:
        lines = [f"{self.name} ({self.kind} image):"]
        lines += [obj.to_text() for obj in self.objects] or ["(no objects visible)"]
        return "\n".join(lines)


@dataclass(frozen=True)
class EpisodeDescription:
    """Everything the planner is told about one episode: the prompt, its images and the scene."""

    prompt: str  # the task prompt; image placeholders stay as {name} tokens
    prompt_images: tuple[ImageDescription, ...]
    environment: ImageDescription
    id_to_segm: dict[int, int] = field(default_factory=dict, compare=False, repr=False)
    id_to_key: dict[int, str] = field(default_factory=dict, compare=False, repr=False)
    # Kept on the side, never shown to the LLM: id_to_segm maps the current scene's ids to the segmentation
    # ids of the observation they were read from (where the executor checks what an action touched);
    # id_to_key, which only a describer with privileged access fills, maps every id, prompt images
    # included, to the episode's object key (the truth the perfect-text matching table is written from).

    def to_text(self) -> str:
        parts = [f"PROMPT: {self.prompt}"]
        if self.prompt_images:
            parts.append("PROMPT IMAGES:")
            parts += [image.to_text() for image in self.prompt_images]
        parts.append("OBJECTS IN THE ENVIRONMENT:")
        parts += [obj.to_text() for obj in self.environment.objects] or ["(no objects visible)"]
        return "\n".join(parts)

    def to_dict(self) -> dict[str, object]:
        """The description as plain JSON data (what `to_text` shows; the side maps are not included)."""
        return {"prompt": self.prompt, "prompt_images": [image.to_dict() for image in self.prompt_images],
                "environment": [obj.to_dict() for obj in self.environment.objects]}

    @property
    def objects(self) -> tuple[ObjectDescription, ...]:
        """Every object in id order: prompt images first, then the current scene."""
        return tuple(obj for image in (*self.prompt_images, self.environment) for obj in image.objects)

    @property
    def scene_ids(self) -> tuple[int, ...]:
        """Ids an action may target: the objects of the current scene."""
        return tuple(obj.id for obj in self.environment.objects)
