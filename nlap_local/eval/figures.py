"""Draws the report's figures (matplotlib Agg, fixed fonts and metadata): PNG for the page, PDF for papers."""

from __future__ import annotations

import textwrap
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from nlap_local.eval.aggregate import Results
from nlap_local.eval.figure_data import (
    Bar,
    Chart,
    ConditionsChart,
    FailuresChart,
    Fill,
    SpeedChart,
    SuccessChart,
    charts,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

DPI = 130
# Every setting that decides how a figure looks, on top of matplotlib's defaults (the user's matplotlibrc is
# ignored): the font ships with matplotlib, so the same versions draw the same pixels anywhere.
FIXED: dict[str, Any] = {
    "font.family": ["DejaVu Sans"],
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "legend.fontsize": 8,
    "figure.titlesize": 12,
    "figure.titleweight": "bold",
    "figure.facecolor": "white",
    "savefig.facecolor": "white",
    "savefig.dpi": DPI,
    "savefig.bbox": None,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.axisbelow": True,
    "hatch.linewidth": 0.6,
    "pdf.fonttype": 42,
    "ps.fonttype": 42,
    "pdf.compression": 6,
    "svg.fonttype": "path",
    "svg.hashsalt": "nlap-local",
    "text.usetex": False,
}
PNG_METADATA: dict[str, str | None] = {"Software": None}
PDF_METADATA: dict[str, Any] = {"CreationDate": None, "ModDate": None, "Producer": None, "Creator": None}


@contextmanager
def fixed_style() -> Iterator[None]:
    """matplotlib's defaults plus FIXED, whatever the user's matplotlibrc says; restored on exit."""
    import matplotlib

    with matplotlib.rc_context():
        matplotlib.rcdefaults()
        params: Any = matplotlib.rcParams  # its stubs take literal keys only
        params.update(FIXED)
        yield


def new_figure(width: float, height: float) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(min(width, 30.0), height), layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _finish(figure: Figure, title: str, note: str, handles: Sequence[Any] = (),
            labels: Sequence[str] = ()) -> None:
    """The title on top; below the plots, in a strip of its own so that it never covers a bar, the legend and
    then the note. The strip's height is worked out from the text, and the figure grows by it."""
    import math

    from matplotlib.layout_engine import ConstrainedLayoutEngine

    width, height = figure.get_figwidth(), figure.get_figheight()
    lines = textwrap.wrap(note, max(40, int(width * 15.5)))  # about 15 characters of 7.5 pt per inch
    columns = rows = 0
    if handles:
        longest = max(len(label) for label in labels)
        columns = max(1, min(len(labels), int((width - 0.4) / (0.5 + 0.062 * longest))))
        rows = math.ceil(len(labels) / columns)
    legend_in = 0.08 + 0.19 * rows if rows else 0.0
    strip = 0.1 + legend_in + 0.14 * len(lines)
    figure.set_figheight(height + strip)
    total = height + strip
    engine = figure.get_layout_engine()
    if isinstance(engine, ConstrainedLayoutEngine):  # new_figure's
        engine.set(rect=(0, strip / total, 1, 1 - strip / total))
    figure.suptitle(title)
    if handles:
        figure.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, strip / total), ncols=columns,
                      frameon=False, borderaxespad=0.2, handlelength=1.6, columnspacing=1.2)
    figure.text(0.012, 0.05 / total, "\n".join(lines), fontsize=7.5, color="#444444", ha="left", va="bottom",
                linespacing=1.25)


def _positions(bars: Sequence[Bar], series: Sequence[str], packed: bool
               ) -> tuple[dict[tuple[str, str], float], dict[str, tuple[float, float]], float]:
    """Where bars stand: each (group, series)'s x, each group's (start, end) and the bars' width.

    By default each series has its slot in every group (groups one unit apart); packed, a group holds just
    the bars it has, side by side, one unit each, so a group of one bar is one bar wide."""
    groups = list(dict.fromkeys(b.group for b in bars))
    present = {(b.group, b.series) for b in bars}
    where: dict[tuple[str, str], float] = {}
    spans: dict[str, tuple[float, float]] = {}
    if not packed:
        width = 0.8 / max(1, len(series))
        for g, group in enumerate(groups):
            for i, name in enumerate(series):
                where[(group, name)] = g + (i - (len(series) - 1) / 2) * width
            spans[group] = (g - 0.5, g + 0.5)
        return where, spans, width
    start = 0.0
    for group in groups:
        mine = [name for name in series if (group, name) in present]
        for i, name in enumerate(mine):
            where[(group, name)] = start + i + 0.5
        spans[group] = (start - 0.45, start + len(mine) + 0.45)
        start += len(mine) + 0.9
    return where, spans, 0.92


def packed_units(bars: Sequence[Bar]) -> float:
    """How many units wide a packed panel is: a unit per bar and 0.9 between groups."""
    return len(bars) + 0.9 * len({b.group for b in bars})


def _bar_style(fill: Fill) -> dict[str, Any]:
    """matplotlib's keywords for a fill: a plain colour, or the face, edge and hatch of a hatched bar."""
    if fill.edge is None:
        return {"color": fill.colour}
    return {"facecolor": fill.colour, "edgecolor": fill.edge, "hatch": fill.hatch}


def _grouped(ax: Axes, bars: Sequence[Bar], series: Sequence[str], fills: Mapping[str, Fill],
             packed: bool = False, values: bool = False) -> dict[str, Any]:
    """Grouped vertical bars in percent with Wilson whiskers; returns a legend handle per series drawn.
    `values` writes each bar's percent above it (and its whisker)."""
    where, spans, width = _positions(bars, series, packed)
    handles: dict[str, Any] = {}
    for name in series:
        mine = [b for b in bars if b.series == name]
        if not mine:
            continue
        xs = [where[(b.group, name)] for b in mine]
        handles[name] = ax.bar(xs, [100 * b.value for b in mine], width * 0.92, label=name, linewidth=0.7,
                               **_bar_style(fills[name]))
        whiskers = [(x, b.value, b.interval) for x, b in zip(xs, mine, strict=True) if b.interval is not None]
        if whiskers:
            ax.errorbar([x for x, _, _ in whiskers], [100 * v for _, v, _ in whiskers],
                        yerr=[[100 * (v - i[0]) for _, v, i in whiskers],
                              [100 * (i[1] - v) for _, v, i in whiskers]],
                        fmt="none", ecolor="#222222", elinewidth=0.8, capsize=2.0, capthick=0.8)
        if values:
            for x, b in zip(xs, mine, strict=True):
                top = b.interval[1] if b.interval is not None else b.value
                ax.text(x, 100 * top + 1.5, f"{100 * b.value:.0f}", ha="center", va="bottom", fontsize=7)
    low, high = min(s for s, _ in spans.values()), max(e for _, e in spans.values())
    per_unit = ax.bbox.width / ax.figure.dpi / (high - low)  # inches per unit, before the layout's squeeze
    names = list(spans)
    slanted = any(len(g) * 0.06 > (spans[g][1] - spans[g][0]) * per_unit * 0.95 for g in names)
    ax.set_xticks([(spans[g][0] + spans[g][1]) / 2 for g in names], names, rotation=25 if slanted else 0,
                  ha="right" if slanted else "center", rotation_mode="anchor" if slanted else "default")
    ax.set_xlim(low, high)
    ax.set_ylim(0, 109 if values else 100)
    ax.set_yticks(range(0, 101, 20))
    ax.grid(axis="y", color="#e5e5e5", linewidth=0.6)
    return handles


def success_figure(chart: SuccessChart) -> Figure:
    groups = len({b.group for b in chart.bars})
    figure = new_figure(max(6.4, 1.6 + groups * (0.3 + 0.16 * len(chart.series))), 4.8)
    ax = figure.add_subplot()
    handles = _grouped(ax, chart.bars, chart.series, chart.fills)
    ax.set_ylabel(chart.ylabel)
    _finish(figure, chart.title, chart.note, list(handles.values()), list(handles))
    return figure


def conditions_figure(chart: ConditionsChart) -> Figure:
    ratios = [packed_units(bars) for bars in chart.panels.values()]
    figure = new_figure(max(6.4, 1.2 + 0.3 * sum(ratios) + 0.35 * len(chart.panels)), 4.6)
    axes = figure.subplots(1, len(chart.panels), sharey=True, squeeze=False, width_ratios=ratios)[0]
    handles: dict[str, Any] = {}
    for ax, (level, bars) in zip(axes, chart.panels.items(), strict=True):
        handles.update(_grouped(ax, bars, chart.series, chart.fills, packed=True, values=True))
        ax.set_title(level)
    axes[0].set_ylabel(chart.ylabel)
    ordered = [s for s in chart.series if s in handles]
    _finish(figure, chart.title, chart.note, [handles[s] for s in ordered], ordered)
    return figure


def failures_figure(chart: FailuresChart) -> Figure:
    stacks = chart.stacks
    figure = new_figure(max(8.0, 5.5 + 0.065 * max(len(s.label) for s in stacks)), 1.9 + 0.42 * len(stacks))
    ax = figure.add_subplot()
    ys = range(len(stacks))
    handles: dict[str, Any] = {}
    lefts = [0.0] * len(stacks)
    for layer in chart.layers:
        handles[layer.name] = ax.barh(list(ys), list(layer.shares), 0.7, left=lefts, color=layer.colour,
                                      label=layer.name, edgecolor="white", linewidth=0.6)
        for y, left, share, k in zip(ys, lefts, layer.shares, layer.counts, strict=True):
            if k and share >= 6:  # a narrower segment has no room for its number
                ax.text(left + share / 2, y, str(k), ha="center", va="center", fontsize=7,
                        color="white" if layer.name != "success" else "black")
        lefts = [a + b for a, b in zip(lefts, layer.shares, strict=True)]
    ax.set_yticks(list(ys), list(chart.labels))
    ax.invert_yaxis()
    ax.set_xlim(0, 100)
    ax.set_xlabel(chart.xlabel)
    ax.grid(axis="x", color="#e5e5e5", linewidth=0.6)
    _finish(figure, chart.title, chart.note, list(handles.values()), list(handles))
    return figure


def speed_figure(chart: SpeedChart) -> Figure:
    panels = chart.panels
    longest = max(len(b.group) for b in panels[0].bars)
    height = 1.6 + 0.38 * sum(len(p.bars) for p in panels) + 0.5 * len(panels)
    figure = new_figure(max(8.0, 5.5 + 0.065 * longest), height)
    ratios = [len(p.bars) + 1 for p in panels]
    axes = figure.subplots(len(panels), 1, squeeze=False, height_ratios=ratios)[:, 0]
    for ax, panel in zip(axes, panels, strict=True):
        ys = list(range(len(panel.bars)))
        ax.barh(ys, [b.value for b in panel.bars], 0.65, color=list(panel.colours))
        top = max((b.value for b in panel.bars), default=0.0) or 1.0
        for y, b, text in zip(ys, panel.bars, panel.texts, strict=True):
            ax.text(b.value + top * 0.01, y, text, va="center", fontsize=7)
        ax.set_yticks(ys, [b.group for b in panel.bars])
        ax.invert_yaxis()
        ax.set_xlim(0, top * 1.15)
        ax.set_title(panel.title, loc="left", fontsize=9)
        ax.grid(axis="x", color="#e5e5e5", linewidth=0.6)
    _finish(figure, chart.title, chart.note)
    return figure


def draw(chart: Chart) -> Figure:
    match chart:
        case SuccessChart():
            return success_figure(chart)
        case ConditionsChart():
            return conditions_figure(chart)
        case FailuresChart():
            return failures_figure(chart)
        case SpeedChart():
            return speed_figure(chart)


def figures(results: Results) -> list[tuple[str, Figure]]:
    """Every figure with data, in display order, as (file stem, figure); call inside fixed_style()."""
    return [(chart.stem, draw(chart)) for chart in charts(results)]


def write_figures(results: Results, folder: Path) -> list[Path]:
    """Write each figure as folder/<stem>.png and <stem>.pdf, byte-identical on every rerun (with the same
    matplotlib); returns the PNGs in display order."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    with fixed_style():
        for stem, figure in figures(results):
            png = folder / f"{stem}.png"
            figure.savefig(png, format="png", dpi=DPI, metadata=PNG_METADATA)
            figure.savefig(folder / f"{stem}.pdf", format="pdf", metadata=PDF_METADATA)
            paths.append(png)
    return paths
