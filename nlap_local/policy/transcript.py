"""Saving an episode run: a JSON transcript and a GIF of the top view before and after each action."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from nlap_local.policy.rollout import EpisodeRun

FRAME_MS = 900
GIF_SCALE = 3


def save_run(run: EpisodeRun, folder: Path, provenance: dict[str, Any] | None = None) -> list[Path]:
    """Write `<task>-<level>-seed<S>.json` (and `.gif` when the run has frames); returns the paths."""
    folder.mkdir(parents=True, exist_ok=True)
    stem = folder / f"{run.task}-{run.level}-seed{run.seed}"
    document = {**run.to_dict(), "description": run.description, "provenance": provenance or {}}
    paths = [stem.with_suffix(".json")]
    paths[0].write_text(json.dumps(document, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    if run.frames:
        paths.append(write_gif(run.frames, stem.with_suffix(".gif")))
    return paths


def write_gif(frames: Any, path: Path) -> Path:
    """An animated GIF of RGB frames (H, W, 3 uint8), enlarged so the 256 x 128 views are readable."""
    from PIL import Image

    images = [Image.fromarray(frame).resize((frame.shape[1] * GIF_SCALE, frame.shape[0] * GIF_SCALE),
                                            Image.Resampling.NEAREST) for frame in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=FRAME_MS, loop=0)
    return path
