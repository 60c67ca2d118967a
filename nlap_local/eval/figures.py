"""The report's figures with matplotlib (Agg, fixed fonts and metadata): PNG for the page, PDF for papers."""

from __future__ import annotations

import textwrap
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from nlap_local.eval.aggregate import Column, Results, Stats, is_ours
from nlap_local.eval.paper import NOVEL_TASK, PAPER_COLUMNS, PLACEMENT, PaperRow
from nlap_local.eval.stats import wilson_interval
from nlap_local.eval.sweep import BASELINES, NO_CONDITION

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

# tab10 without its grey (greys are the baselines'), then tab20's light shades
PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf",
           "#aec7e8", "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5", "#c49c94", "#f7b6d2", "#dbdb8d", "#9edae5")
GREYS = ("#7f7f7f", "#4d4d4d", "#b3b3b3", "#333333")
SUCCESS_COLOUR = "#2ca02c"
# one colour per failure reason, the same in every run: the planner's taxonomy in the order a plan meets it
REASON_COLOURS = ("#d62728", "#ffbb78", "#c49c94", "#9467bd", "#8c564b", "#ff7f0e", "#1f77b4", "#e377c2", "#bcbd22", "#17becf")
PAPER_NLAP, PAPER_NO_COT = "paper GPT-3.5 NLaP", "paper GPT-3.5 NLaP w/o CoT"
PAPER_STYLE = {PAPER_NLAP: {"facecolor": "#f0f0f0", "edgecolor": "#555555", "hatch": "////"},
               PAPER_NO_COT: {"facecolor": "#ffffff", "edgecolor": "#999999", "hatch": "...."}}
BASELINE_SERIES = "baseline (no prompt condition)"


@dataclass(frozen=True)
class Bar:
    """One bar: where it stands (group), what it is (series, a legend entry) and its value with an interval.

    Rates are fractions in [0, 1]; `interval` is None for values without one (the paper's published rates,
    speeds); `n` is the number of episodes behind the value (0 for published rates)."""

    group: str
    series: str
    value: float
    interval: tuple[float, float] | None = None
    n: int = 0


@dataclass(frozen=True)
class Stack:
    """One horizontal stacked bar of the failure taxonomy: a column's episodes split by outcome."""

    label: str
    n: int
    segments: tuple[tuple[str, int], ...]  # ("success", k), then (reason, episodes), in REASON order


def group_name(column: Column) -> str:
    """A column's model, with its describer when that is not the default."""
    return column.model if column.describer == "ground_truth" else f"{column.model} [{column.describer}]"


def condition_label(condition: str) -> str:
    """A condition as a legend shows it: our modes carry "(ours)" as report columns do; baselines: none."""
    if condition == NO_CONDITION:
        return BASELINE_SERIES
    return condition + (" (ours)" if is_ours(condition) else "")


def column_colours(results: Results) -> dict[str, str]:
    """A colour per column label, by report order: models from PALETTE, baselines grey."""
    out: dict[str, str] = {}
    models = baselines = 0
    for column in results.column_list():
        if column.model in BASELINES:
            out[column.label] = GREYS[baselines % len(GREYS)]
            baselines += 1
        else:
            out[column.label] = PALETTE[models % len(PALETTE)]
            models += 1
    return out


def _stats_bar(group: str, series: str, stats: Stats | None) -> list[Bar]:
    return [Bar(group, series, stats.rate, stats.interval, stats.n)] if stats is not None and stats.n else []


def success_bars(results: Results, level: str) -> list[Bar]:
    """The paper's table at L1 (placement) or L4 (novel tasks) as bars: per task with records, each report
    column, then the paper's GPT-3.5 NLaP and NLaP w/o CoT."""
    rows: Sequence[PaperRow] = PLACEMENT if level == "L1" else NOVEL_TASK if level == "L4" else ()
    nlap, no_cot = PAPER_COLUMNS.index("NLaP"), PAPER_COLUMNS.index("NLaP w/o CoT")
    columns = results.column_list()
    out: list[Bar] = []
    for row in rows:
        ours = [b for c in columns for b in _stats_bar(row.task, c.label, results.get(row.task, level, c))]
        if ours:
            out += [*ours, Bar(row.task, PAPER_NLAP, row.rates[nlap] / 100),
                    Bar(row.task, PAPER_NO_COT, row.rates[no_cot] / 100)]
    return out


def other_bars(results: Results) -> list[Bar]:
    """Tasks and levels outside the paper's tables (as report.py's other table): per pair, each column."""
    paper = {(r.task, "L1") for r in PLACEMENT} | {(r.task, "L4") for r in NOVEL_TASK}
    return [b for task, level in results.pairs() if (task, level) not in paper for c in results.column_list()
            for b in _stats_bar(f"{task} ({level})", c.label, results.get(task, level, c))]


def condition_bars(results: Results) -> dict[str, list[Bar]]:
    """Per level with records: per model (a group) and condition (a series), the paper's average (mean of
    per-task rates over the tasks the column ran at that level) with the Wilson interval of the pooled
    episodes; baselines are groups of their own."""
    out: dict[str, list[Bar]] = {}
    for level in sorted({lv for _, lv in results.pairs()}):
        pairs = [p for p in results.pairs() if p[1] == level]
        bars = []
        for column in results.column_list():
            mean, _ = results.average(pairs, column)
            cells = [s for t, lv in pairs if (s := results.get(t, lv, column)) is not None]
            if mean is None:
                continue
            k, n = sum(s.successes for s in cells), sum(s.n for s in cells)
            series = condition_label(column.condition)
            bars.append(Bar(group_name(column), series, mean, wilson_interval(k, n), n))
        if bars:
            out[level] = bars
    return out


def reason_order(results: Results) -> list[str]:
    """Every failure reason in the results: the planner's taxonomy in its order, then any other, by name."""
    from nlap_local.policy.execute import REASONS

    seen = {r for s in results.columns.values() for r in s.reasons}
    return [r for r in REASONS if r in seen] + sorted(seen - set(REASONS))


def failure_stacks(results: Results) -> list[Stack]:
    """Per report column: its successes and its failed episodes per reason."""
    order = reason_order(results)
    out = []
    for column in results.column_list():
        s = results.columns[column]
        segments = (("success", s.successes), *((r, s.reasons[r]) for r in order if s.reasons[r]))
        out.append(Stack(column.label, s.n, segments))
    return out


def speed_bars(results: Results) -> tuple[list[Bar], list[Bar]]:
    """Seconds per episode for every column; completion tokens/s for the model columns that timed a model."""
    seconds, tokens = [], []
    for column in results.column_list():
        s = results.columns[column]
        seconds.append(Bar(column.label, column.label, s.mean(s.seconds), None, s.n))
        if column.model not in BASELINES and s.llm_seconds > 0:
            tokens.append(Bar(column.label, column.label, s.tokens_per_second, None, s.n))
    return seconds, tokens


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


def _grouped(ax: Axes, bars: Sequence[Bar], series: Sequence[str], style: Mapping[str, Mapping[str, Any]],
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
                               **style[name])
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


def success_figure(results: Results, bars: Sequence[Bar], title: str, note: str) -> Figure:
    colours = column_colours(results)
    drawn = {b.series for b in bars}  # a slot for each column with a bar here, then the paper's
    series = [name for name in (*(c.label for c in results.column_list()), PAPER_NLAP, PAPER_NO_COT)
              if name in drawn]
    style = {name: PAPER_STYLE.get(name, {"color": colours.get(name, GREYS[0])}) for name in series}
    groups = len({b.group for b in bars})
    figure = new_figure(max(6.4, 1.6 + groups * (0.3 + 0.16 * len(series))), 4.8)
    ax = figure.add_subplot()
    handles = _grouped(ax, bars, series, style)
    ax.set_ylabel("success (% of episodes)")
    _finish(figure, title, note, list(handles.values()), list(handles))
    return figure


def conditions_figure(panels: Mapping[str, Sequence[Bar]]) -> Figure:
    series = list(dict.fromkeys(b.series for bars in panels.values() for b in bars))
    series.sort(key=lambda s: s == BASELINE_SERIES)
    models = [s for s in series if s != BASELINE_SERIES]
    style: dict[str, dict[str, Any]] = {s: {"color": PALETTE[i % len(PALETTE)]} for i, s in enumerate(models)}
    style[BASELINE_SERIES] = {"color": GREYS[0]}
    ratios = [packed_units(bars) for bars in panels.values()]
    figure = new_figure(max(6.4, 1.2 + 0.3 * sum(ratios) + 0.35 * len(panels)), 4.6)
    axes = figure.subplots(1, len(panels), sharey=True, squeeze=False, width_ratios=ratios)[0]
    handles: dict[str, Any] = {}
    for ax, (level, bars) in zip(axes, panels.items(), strict=True):
        handles.update(_grouped(ax, bars, series, style, packed=True, values=True))
        ax.set_title(level)
    axes[0].set_ylabel("mean success over tasks (%)")
    ordered = [s for s in series if s in handles]
    note = ("Bars: the paper's average, the unweighted mean of the per-task success rates over the tasks "
            "each column ran at that level (as `nlap compare`). Whiskers: Wilson 95 % interval of all of "
            "that level's episodes pooled.")
    if any(s.endswith(" (ours)") for s in ordered):
        note += " (ours): modes the paper did not have (docs/planner.md), not its protocol."
    _finish(figure, "Success per model and condition", note, [handles[s] for s in ordered], ordered)
    return figure


def failures_figure(stacks: Sequence[Stack], reasons: Sequence[str]) -> Figure:
    from nlap_local.policy.execute import REASONS

    extra = [r for r in reasons if r not in REASONS]
    colours = {"success": SUCCESS_COLOUR}
    colours.update((r, REASON_COLOURS[i % len(REASON_COLOURS)]) for i, r in enumerate(REASONS))
    colours.update((r, GREYS[i % len(GREYS)]) for i, r in enumerate(extra))
    figure = new_figure(max(8.0, 5.5 + 0.065 * max(len(s.label) for s in stacks)), 1.9 + 0.42 * len(stacks))
    ax = figure.add_subplot()
    ys = range(len(stacks))
    handles: dict[str, Any] = {}
    lefts = [0.0] * len(stacks)
    for name in ["success", *reasons]:
        counts = [dict(s.segments).get(name, 0) for s in stacks]
        if not any(counts):
            continue
        shares = [100 * k / s.n if s.n else 0.0 for k, s in zip(counts, stacks, strict=True)]
        handles[name] = ax.barh(list(ys), shares, 0.7, left=lefts, color=colours[name], label=name,
                                edgecolor="white", linewidth=0.6)
        for y, left, share, k in zip(ys, lefts, shares, counts, strict=True):
            if k and share >= 6:
                ax.text(left + share / 2, y, str(k), ha="center", va="center", fontsize=7,
                        color="white" if name != "success" else "black")
        lefts = [a + b for a, b in zip(lefts, shares, strict=True)]
    ax.set_yticks(list(ys), [f"{s.label}  (n={s.n})" for s in stacks])
    ax.invert_yaxis()
    ax.set_xlim(0, 100)
    ax.set_xlabel("% of the column's episodes")
    ax.grid(axis="x", color="#e5e5e5", linewidth=0.6)
    _finish(figure, "Outcomes and failure reasons per column",
            "Each bar: a column's episodes, split into successes and the failure taxonomy's reasons (the "
            "first thing that went wrong); numbers inside are episodes.",
            list(handles.values()), list(handles))
    return figure


def speed_figure(seconds: Sequence[Bar], tokens: Sequence[Bar], colours: Mapping[str, str]) -> Figure:
    panels = [(seconds, "seconds per episode (describe, plan, execute)", "{:.2f} s")]
    if tokens:
        panels.append((tokens, "completion tokens/s (prefill + decode time)", "{:.1f}"))
    longest = max(len(b.group) for b in seconds)
    height = 1.6 + 0.38 * sum(len(bars) for bars, _, _ in panels) + 0.5 * len(panels)
    figure = new_figure(max(8.0, 5.5 + 0.065 * longest), height)
    axes = figure.subplots(len(panels), 1, squeeze=False, height_ratios=[len(p[0]) + 1 for p in panels])[:, 0]
    for ax, (bars, label, fmt) in zip(axes, panels, strict=True):
        ys = list(range(len(bars)))
        ax.barh(ys, [b.value for b in bars], 0.65, color=[colours.get(b.series, GREYS[0]) for b in bars])
        top = max((b.value for b in bars), default=0.0) or 1.0
        for y, b in zip(ys, bars, strict=True):
            ax.text(b.value + top * 0.01, y, fmt.format(b.value), va="center", fontsize=7)
        ax.set_yticks(ys, [b.group for b in bars])
        ax.invert_yaxis()
        ax.set_xlim(0, top * 1.15)
        ax.set_title(label, loc="left", fontsize=9)
        ax.grid(axis="x", color="#e5e5e5", linewidth=0.6)
    _finish(figure, "Speed per column",
            "Means over each column's episodes. Baselines run no model, so they have no tokens/s. With "
            "parallel > 1 these are each episode's own time in flight (latency), not throughput.")
    return figure


def figures(results: Results) -> list[tuple[str, Figure]]:
    """Every figure with data, in display order, as (file stem, figure); call inside fixed_style()."""
    out = []
    published = ("Whiskers: Wilson 95 % interval of our episodes. Hatched: the paper's published "
                 "GPT-3.5-turbo NLaP and NLaP w/o CoT (>= 30 episodes per task), for comparison. Only tasks "
                 "with records.")
    for level, title in (("L1", "Placement generalization (L1)"), ("L4", "Novel task generalization (L4)")):
        bars = success_bars(results, level)
        if bars:
            out.append((f"success-{level}", success_figure(results, bars, f"Success per task: {title}",
                                                           published)))
    other = other_bars(results)
    if other:
        out.append(("success-other", success_figure(
            results, other, "Success per task: tasks and levels outside the paper's tables",
            "Whiskers: Wilson 95 % interval. The paper published no numbers for these (it excluded twist and "
            "novel_adj_and_noun).")))
    panels = condition_bars(results)
    if panels:
        out.append(("conditions", conditions_figure(panels)))
    stacks = failure_stacks(results)
    if stacks:
        out.append(("failures", failures_figure(stacks, reason_order(results))))
    seconds, tokens = speed_bars(results)
    if seconds:
        out.append(("speed", speed_figure(seconds, tokens, column_colours(results))))
    return out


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
