"""Plain data passed between the task layer and its consumers: episode specs, prompts, goals."""

from __future__ import annotations

import re
from dataclasses import dataclass, field

LEVELS = ("L1", "L2", "L3", "L4")
PLACEHOLDER = re.compile(r"\{([A-Za-z0-9_]+)\}")


@dataclass(frozen=True)
class TablePose:
    """A pose on the table as a task spec writes it: body-origin position (m) and yaw about world +z (rad)
    (plain data; the simulator's quaternion pose is `sim.types.BodyPose`)."""

    x: float
    y: float
    z: float = 0.0
    yaw: float = 0.0


@dataclass(frozen=True)
class ObjectSpec:
    """One object to create: shape and texture names from `nlap_local.sim.vocab`, where and how.

    `key` names the object inside the episode ("dragged", "base", "distractor_1", ...). `size` is the
    sampled nominal (x, y, z) size (it matters for containers, hexagons, sweep props); `scale` multiplies
    the rendered geometry per axis (novel_adj's short/tall objects, the sweep prompt's x7 block).
    """

    key: str
    shape: str
    texture: str
    pose: TablePose
    size: tuple[float, float, float]
    fixed: bool = False
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)


@dataclass(frozen=True)
class PromptAsset:
    """The content of one image placeholder.

    kind "object": one object drawn alone on white at (0.5, 0, 0) with yaw +pi/2 (the pose in `objects`
    is ignored); kind "scene": the objects on the table at exactly their poses, with no physics. The
    objects' `key`s name the workspace objects they depict; objects that exist only in the prompt
    (support examples, scene-only distractors) have keys starting with "prompt_".
    """

    name: str
    kind: str  # "object" | "scene"
    objects: tuple[ObjectSpec, ...]


@dataclass(frozen=True)
class TextSegment:
    """Literal prompt text between images."""

    text: str


@dataclass(frozen=True)
class ImageSegment:
    """A reference to the prompt asset called `name`."""

    name: str


Segment = TextSegment | ImageSegment


@dataclass(frozen=True)
class Prompt:
    """A filled prompt: `text` keeps one `{name}` token per image; `assets` holds those images."""

    template: str
    text: str
    assets: tuple[PromptAsset, ...]

    def asset(self, name: str) -> PromptAsset:
        """The asset for placeholder `name`."""
        for asset in self.assets:
            if asset.name == name:
                return asset
        raise KeyError(name)

    @property
    def segments(self) -> tuple[Segment, ...]:
        """The prompt as text and image segments in reading order (empty text pieces dropped)."""
        out: list[Segment] = []
        pos = 0
        for match in PLACEHOLDER.finditer(self.text):
            if match.start() > pos:
                out.append(TextSegment(self.text[pos:match.start()]))
            out.append(ImageSegment(match.group(1)))
            pos = match.end()
        if pos < len(self.text):
            out.append(TextSegment(self.text[pos:]))
        return tuple(out)


@dataclass(frozen=True)
class Target:
    """A place a goal object must reach: a fixed point, or the settled initial pose of object `of`.

    With `of` set, x/y are offsets (normally 0) added to that object's position and `yaw` is the offset
    added to its yaw. `yaw` None means "position only".
    """

    x: float = 0.0
    y: float = 0.0
    yaw: float | None = None
    of: str | None = None


@dataclass(frozen=True)
class Zone:
    """An axis-aligned rectangle on the table (sweep targets and constraints)."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float

    def contains(self, x: float, y: float) -> bool:
        return self.x_min <= x <= self.x_max and self.y_min <= y <= self.y_max

    @property
    def center(self) -> tuple[float, float]:
        return ((self.x_min + self.x_max) / 2, (self.y_min + self.y_max) / 2)


@dataclass(frozen=True)
class Goal:
    """One object to bring to any of `targets` (within `eps` m, and `rot_eps` rad where a target has a
    yaw, modulo `symmetry`), or fully inside `zone` for sweeps.

    Goals of the lowest pending `phase` are tested together after each step; a sequential task gives
    each goal its own phase. `oracle_only` goals guide the oracle and never count for the agent.
    """

    obj: str
    targets: tuple[Target, ...] = ()
    eps: float = 0.1
    rot_eps: float | None = None
    symmetry: float | None = None
    phase: int = 0
    oracle_only: bool = False
    zone: Zone | None = None


@dataclass(frozen=True)
class EpisodeSpec:
    """Everything that defines one episode, sampled from a seed without the simulator.

    `params` carries task-specific plain values (angles, counts, layout numbers) the task's success
    check and oracle read back; `distractors` are the keys the two-sided distractor rule applies to.
    """

    task: str
    level: str
    seed: int
    primitive: str
    step_budget: int
    objects: tuple[ObjectSpec, ...]
    prompt: Prompt
    goals: tuple[Goal, ...]
    distractors: tuple[str, ...] = ()
    params: tuple[tuple[str, object], ...] = field(default_factory=tuple)

    def object_spec(self, key: str) -> ObjectSpec:
        """The object called `key`."""
        for obj in self.objects:
            if obj.key == key:
                return obj
        raise KeyError(key)

    def param(self, name: str, default: object = None) -> object:
        """A task-specific parameter."""
        return dict(self.params).get(name, default)
