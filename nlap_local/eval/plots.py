"""PNG bar charts with Pillow: success per task, CoT vs w/o CoT per model, Wilson intervals as whiskers."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from nlap_local.eval.paper import NOVEL_TASK, PLACEMENT
from nlap_local.eval.sweep import NO_CONDITION

if TYPE_CHECKING:
    from nlap_local.eval.aggregate import Results

COLOURS = {"cot": (31, 119, 180), "no_cot": (255, 127, 14), "zero_shot": (44, 160, 44), NO_CONDITION: (127, 127, 127)}
OTHER = (148, 103, 189)
WIDTH, HEIGHT, LEFT, RIGHT, TOP, BOTTOM = 760, 380, 56, 16, 40, 96
BAR, GAP, GROUP_MIN = 26, 22, 84
PAPER_GROUP = "paper (GPT-3.5)"


@dataclass(frozen=True)
class Bar:
    """One bar: its group (a model), condition, success rate and interval (None for published rates)."""

    group: str
    condition: str
    rate: float
    interval: tuple[float, float] | None
    label: str


def bars_for(results: Results, task: str, level: str) -> list[Bar]:
    """The bars of one task's chart: each column, then the paper's NLaP w/o CoT and NLaP when it has them."""
    out = []
    for column in results.column_list():
        s = results.get(task, level, column)
        if s is not None and s.n:
            group = column.model if column.describer == "ground_truth" else f"{column.model} [{column.describer}]"
            out.append(Bar(group, column.condition, s.rate, s.interval, f"{100 * s.rate:.0f} (n={s.n})"))
    published = {r.task: r for r in (PLACEMENT if level == "L1" else NOVEL_TASK if level == "L4" else ())}
    if task in published:
        no_cot, cot = published[task].rates[2], published[task].rates[3]
        out += [Bar(PAPER_GROUP, "cot", cot / 100, None, f"{cot}"), Bar(PAPER_GROUP, "no_cot", no_cot / 100, None,
                                                                            f"{no_cot}")]
    return out


def draw_chart(title: str, bars: list[Bar], path: Path) -> Path:
    """Grouped bars (a group per model, a colour per condition) with whiskers, axis and legend."""
    from PIL import Image, ImageDraw, ImageFont

    groups = list(dict.fromkeys(b.group for b in bars))
    per_group = {g: [b for b in bars if b.group == g] for g in groups}
    width = max(WIDTH, LEFT + RIGHT + sum(max(len(v) * BAR, GROUP_MIN) + GAP for v in per_group.values()) + GAP)
    image = Image.new("RGB", (width, HEIGHT), "white")
    draw = ImageDraw.Draw(image)
    font, small = ImageFont.load_default(size=14), ImageFont.load_default(size=11)
    plot_h = HEIGHT - TOP - BOTTOM

    def y_of(rate: float) -> float:
        return TOP + plot_h * (1 - rate)

    draw.text((LEFT, 10), title, fill="black", font=font)
    for tick in range(0, 101, 25):
        y = y_of(tick / 100)
        draw.line((LEFT, y, width - RIGHT, y), fill=(225, 225, 225))
        draw.text((LEFT - 8, y), f"{tick}", fill="black", font=small, anchor="rm")
    draw.line((LEFT, TOP, LEFT, TOP + plot_h), fill="black")
    x: float = LEFT + GAP
    for group in groups:
        start = x
        x += max(0, GROUP_MIN - len(per_group[group]) * BAR) / 2
        for bar in per_group[group]:
            colour = COLOURS.get(bar.condition, OTHER)
            fill = colour if bar.interval is not None else tuple(min(255, c + 90) for c in colour)
            draw.rectangle((x, y_of(bar.rate), x + BAR - 4, TOP + plot_h), fill=fill, outline=colour)
            if bar.interval is not None:
                mid = x + (BAR - 4) / 2
                draw.line((mid, y_of(bar.interval[0]), mid, y_of(bar.interval[1])), fill="black", width=1)
                for end in bar.interval:
                    draw.line((mid - 4, y_of(end), mid + 4, y_of(end)), fill="black")
            draw.text((x + (BAR - 4) / 2, y_of(bar.rate) - 3), bar.label.split(" ")[0], fill="black", font=small,
                      anchor="mb")
            x += BAR
        x = max(x, start + GROUP_MIN)
        draw.text(((start + x) / 2, TOP + plot_h + 8), group[:28], fill="black", font=small, anchor="mt")
        x += GAP
    _legend(draw, small, sorted({b.condition for b in bars}), TOP + plot_h + 34)
    draw.text((LEFT, HEIGHT - 18), "success % per episode group; whiskers: Wilson 95 %; pale bars: published",
              fill=(90, 90, 90), font=small)
    path.parent.mkdir(parents=True, exist_ok=True)
    image.save(path)
    return path


def _legend(draw: object, font: object, conditions: list[str], y: int) -> None:
    x = LEFT
    for condition in conditions:
        colour = COLOURS.get(condition, OTHER)
        draw.rectangle((x, y, x + 12, y + 12), fill=colour)  # type: ignore[attr-defined]
        name = "baseline" if condition == NO_CONDITION else condition
        draw.text((x + 16, y), name, fill="black", font=font)  # type: ignore[attr-defined]
        x += 24 + 8 * len(name)


def task_plots(results: Results, folder: Path) -> list[Path]:
    """One chart per task and level with records: plots/<task>-<level>.png."""
    paths = []
    for task, level in results.pairs():
        bars = bars_for(results, task, level)
        if bars:
            paths.append(draw_chart(f"{task} ({level})", bars, folder / f"{task}-{level}.png"))
    return paths
