"""Saving an episode run: a JSON transcript and a GIF of the top view before and after each action."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from nlap_local.eval.rollout import EpisodeRun

FRAME_MS = 900
GIF_SCALE = 3
CAPTION_PX = 18


def save_run(run: EpisodeRun, folder: Path, provenance: dict[str, Any] | None = None) -> list[Path]:
    """Write `<task>-<level>-seed<S>.json` (and `.gif` when the run has frames); returns the paths."""
    folder.mkdir(parents=True, exist_ok=True)
    stem = folder / f"{run.task}-{run.level}-seed{run.seed}"
    document = {**run.to_dict(), "description": run.description, "provenance": provenance or {}}
    paths = [stem.with_suffix(".json")]
    paths[0].write_text(json.dumps(document, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    if run.frames:
        paths.append(write_gif(run.frames, stem.with_suffix(".gif"), captions(run)))
    return paths


def captions(run: EpisodeRun) -> list[str]:
    """One line per frame: the start, then each action with what became of it (in closed loop, each action is
    its own round's plan; a last round that ran nothing says so)."""
    lines = [f"{run.task} {run.level} seed {run.seed}: before any action"]
    for step in run.outcome.steps:
        a = step.planned
        planned_in = f" (round {step.index + 1})" if run.rounds else ""
        lines.append(f"after action {step.index + 1}{planned_in}: {a.action_type} id {a.target_object_id} "
                     f"({a.start.x:.0f}, {a.start.y:.0f}) -> ({a.end.x:.0f}, {a.end.y:.0f}): "
                     f"{', '.join(step.issues) or 'ok'}")
    last = run.rounds[-1] if run.rounds else None
    if last is not None and last.step is None:
        lines[-1] += f" | round {len(run.rounds)}: " + ("said done" if last.result.plan.done else "no plan")
    verdict = "SUCCESS" if run.outcome.success else f"FAILED ({run.outcome.reason})"
    lines[-1] += f" | {verdict}"
    return lines


def write_gif(frames: Any, path: Path, lines: list[str] | None = None) -> Path:
    """An animated GIF of RGB frames (H, W, 3 uint8), enlarged so the 256 x 128 views are readable, each
    with its caption above (which also keeps an unchanged scene as its own frame)."""
    from PIL import Image, ImageDraw

    images = []
    for k, frame in enumerate(frames):
        view = Image.fromarray(frame).resize((frame.shape[1] * GIF_SCALE, frame.shape[0] * GIF_SCALE),
                                             Image.Resampling.NEAREST)
        canvas = Image.new("RGB", (view.width, view.height + CAPTION_PX), "white")
        canvas.paste(view, (0, CAPTION_PX))
        if lines and k < len(lines):
            ImageDraw.Draw(canvas).text((4, 4), lines[k], fill="black")
        images.append(canvas)
    images[0].save(path, save_all=True, append_images=images[1:], duration=FRAME_MS, loop=0)
    return path
