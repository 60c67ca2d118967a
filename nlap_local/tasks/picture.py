"""Pictures of an episode for people: the prompt as text with its images inline, and the two views."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from nlap_local.tasks.base import Task
from nlap_local.tasks.spec import EpisodeSpec, ImageSegment, TextSegment

WIDTH, PAD, LINE = 1100, 8, 22
THUMB = (256, 128)  # a prompt image at full observation size, so small objects stay readable


def prompt_picture(spec: EpisodeSpec, images: dict[str, np.ndarray], view: str = "front") -> Any:
    """A PIL image: the prompt's words flowed left to right with each placeholder's image inline."""
    from PIL import Image, ImageDraw, ImageFont

    font = ImageFont.load_default()
    items: list[tuple[str, Any]] = []
    for seg in spec.prompt.segments:
        if isinstance(seg, TextSegment):
            items += [("word", w) for w in seg.text.split()]
        elif isinstance(seg, ImageSegment):
            items.append(("image", (seg.name, images[seg.name])))
    rows: list[list[tuple[int, str, Any]]] = [[]]
    x = PAD
    for kind, item in items:
        width = THUMB[0] if kind == "image" else int(font.getlength(item + " "))
        if x + width > WIDTH - PAD and rows[-1]:
            rows.append([])
            x = PAD
        rows[-1].append((x, kind, item))
        x += width + PAD
    heights = [THUMB[1] + LINE if any(k == "image" for _, k, _ in r) else LINE for r in rows]
    canvas = Image.new("RGB", (WIDTH, sum(heights) + 2 * PAD + LINE), "white")
    draw = ImageDraw.Draw(canvas)
    draw.text((PAD, PAD), f"{spec.task}  level {spec.level}  seed {spec.seed}  ({view} view of each image)",
              fill=(90, 90, 90), font=font)
    y = PAD + LINE
    for row, height in zip(rows, heights, strict=True):
        for x0, kind, item in row:
            if kind == "word":
                draw.text((x0, y + height - LINE), item, fill="black", font=font)
            else:
                name, rgb = item
                canvas.paste(Image.fromarray(rgb).resize(THUMB), (x0, y))
                draw.rectangle((x0, y, x0 + THUMB[0] - 1, y + THUMB[1] - 1), outline=(160, 160, 160))
                draw.text((x0, y + THUMB[1] + 2), "{" + name + "}", fill=(30, 60, 160), font=font)
        y += height
    return canvas


def write_show(task: Task, spec: EpisodeSpec, out: Path) -> list[Path]:
    """Write prompt.png, front.png, top.png and spec.json for one episode into `out`."""
    from PIL import Image

    out.mkdir(parents=True, exist_ok=True)
    paths = []
    with task.build(spec) as episode:
        assets = episode.render_prompt()
        for view in ("front", "top"):
            images = {name: a.images[view].rgb for name, a in assets.items()}
            path = out / ("prompt.png" if view == "front" else "prompt_top.png")
            prompt_picture(spec, images, view).save(path)
            paths.append(path)
        for view, image in episode.render_views().items():
            path = out / f"{view}.png"
            Image.fromarray(image.rgb).resize((512, 256), Image.Resampling.NEAREST).save(path)
            paths.append(path)
    path = out / "spec.json"
    path.write_text(json.dumps(asdict(spec), indent=1, default=str) + "\n")
    paths.append(path)
    return paths
