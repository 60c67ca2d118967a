"""What the report's figures show, without matplotlib: bars, stacks, series, colours, labels and notes."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from nlap_local.eval.aggregate import Column, Results, Stats, is_ours
from nlap_local.eval.paper import NOVEL_TASK, PAPER_COLUMNS, PLACEMENT, PaperRow
from nlap_local.eval.stats import wilson_interval
from nlap_local.eval.sweep import BASELINES, NO_CONDITION

# tab10 without its grey (greys are the baselines'), then tab20's light shades
PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf",
           "#aec7e8", "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5", "#c49c94", "#f7b6d2", "#dbdb8d", "#9edae5")
GREYS = ("#7f7f7f", "#4d4d4d", "#b3b3b3", "#333333")
SUCCESS_COLOUR = "#2ca02c"
# one colour per failure reason, the same in every run: the planner's taxonomy in the order a plan meets it
REASON_COLOURS = ("#d62728", "#ffbb78", "#c49c94", "#9467bd", "#8c564b", "#ff7f0e", "#1f77b4", "#e377c2", "#bcbd22", "#17becf")
PAPER_NLAP, PAPER_NO_COT = "paper GPT-3.5 NLaP", "paper GPT-3.5 NLaP w/o CoT"
BASELINE_SERIES = "baseline (no prompt condition)"
PAPER_LEVELS = (("L1", "Placement generalization (L1)"), ("L4", "Novel task generalization (L4)"))
PUBLISHED_NOTE = ("Whiskers: Wilson 95 % interval of our episodes. Hatched: the paper's published "
                  "GPT-3.5-turbo NLaP and NLaP w/o CoT (>= 30 episodes per task), for comparison. Only tasks "
                  "with records.")
OTHER_NOTE = ("Whiskers: Wilson 95 % interval. The paper published no numbers for these (it excluded "
              "twist and novel_adj_and_noun).")
CONDITIONS_NOTE = ("Bars: the paper's average, the unweighted mean of the per-task success rates over the "
                   "tasks each column ran at that level (as `nlap compare`). Whiskers: Wilson 95 % interval "
                   "of all of that level's episodes pooled.")
OURS_NOTE = " (ours): modes the paper did not have (docs/planner.md), not its protocol."
FAILURES_NOTE = ("Each bar: a column's episodes, split into successes and the failure taxonomy's reasons "
                 "(the first thing that went wrong); numbers inside are episodes.")
SPEED_NOTE = ("Means over each column's episodes. Baselines run no model, so they have no tokens/s. With "
              "parallel > 1 these are each episode's own time in flight (latency), not throughput.")


@dataclass(frozen=True)
class Fill:
    """How a series' bars are filled: a colour, or (the paper's published bars) face, edge and hatch."""

    colour: str
    edge: str | None = None
    hatch: str | None = None


PAPER_FILLS = {PAPER_NLAP: Fill("#f0f0f0", "#555555", "////"),
               PAPER_NO_COT: Fill("#ffffff", "#999999", "....")}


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


@dataclass(frozen=True)
class Layer:
    """One outcome across the failure stacks: its episodes and percent of each stack, in stack order."""

    name: str
    colour: str
    counts: tuple[int, ...]
    shares: tuple[float, ...]


@dataclass(frozen=True)
class SuccessChart:
    """Success per task: a group per task, a slot per series in every group, Wilson whiskers."""

    stem: str
    title: str
    note: str
    bars: tuple[Bar, ...]
    series: tuple[str, ...]  # in legend order
    fills: Mapping[str, Fill]
    ylabel: str = "success (% of episodes)"


@dataclass(frozen=True)
class ConditionsChart:
    """A panel per level: a group per model, a bar per condition it ran, the percent written above."""

    panels: Mapping[str, tuple[Bar, ...]]  # level -> its bars
    series: tuple[str, ...]  # in legend order, the baselines last
    fills: Mapping[str, Fill]
    note: str
    stem: str = "conditions"
    title: str = "Success per model and condition"
    ylabel: str = "mean success over tasks (%)"


@dataclass(frozen=True)
class FailuresChart:
    """A horizontal stack per column: the layers (success, then each reason) in percent of its episodes."""

    stacks: tuple[Stack, ...]
    labels: tuple[str, ...]  # a stack's label with its episode count
    layers: tuple[Layer, ...]
    stem: str = "failures"
    title: str = "Outcomes and failure reasons per column"
    note: str = FAILURES_NOTE
    xlabel: str = "% of the column's episodes"


@dataclass(frozen=True)
class SpeedPanel:
    """One horizontal bar per column with its value written beside it."""

    title: str
    bars: tuple[Bar, ...]
    colours: tuple[str, ...]
    texts: tuple[str, ...]


@dataclass(frozen=True)
class SpeedChart:
    """Seconds per episode, then (when a model was timed) completion tokens/s."""

    panels: tuple[SpeedPanel, ...]
    stem: str = "speed"
    title: str = "Speed per column"
    note: str = SPEED_NOTE


Chart = SuccessChart | ConditionsChart | FailuresChart | SpeedChart


def group_name(column: Column) -> str:
    """A column's model, with its describer when that is not the default."""
    from nlap_local.backends.modelref import display_name

    model = display_name(column.model)
    return model if column.describer == "ground_truth" else f"{model} [{column.describer}]"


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


def success_chart(results: Results, stem: str, bars: Sequence[Bar], title: str, note: str) -> SuccessChart:
    """A slot per column with a bar here, in report order, then the paper's; a column keeps its colour."""
    colours = column_colours(results)
    drawn = {b.series for b in bars}
    series = tuple(name for name in (*(c.label for c in results.column_list()), PAPER_NLAP, PAPER_NO_COT)
                   if name in drawn)
    fills = {name: PAPER_FILLS.get(name, Fill(colours.get(name, GREYS[0]))) for name in series}
    return SuccessChart(stem, title, note, tuple(bars), series, fills)


def conditions_chart(panels: Mapping[str, Sequence[Bar]]) -> ConditionsChart:
    """Conditions in order of appearance, each a PALETTE colour, the baselines last and grey."""
    series = list(dict.fromkeys(b.series for bars in panels.values() for b in bars))
    series.sort(key=lambda s: s == BASELINE_SERIES)
    fills = {s: Fill(GREYS[0] if s == BASELINE_SERIES else PALETTE[i % len(PALETTE)])
             for i, s in enumerate(series)}
    ours = any(s.endswith(" (ours)") for s in series)
    return ConditionsChart({level: tuple(bars) for level, bars in panels.items()}, tuple(series), fills,
                           CONDITIONS_NOTE + (OURS_NOTE if ours else ""))


def reason_colours(reasons: Sequence[str]) -> dict[str, str]:
    """Success green; a taxonomy reason its REASON_COLOURS entry by taxonomy position; any other a grey."""
    from nlap_local.policy.execute import REASONS

    extra = [r for r in reasons if r not in REASONS]
    colours = {"success": SUCCESS_COLOUR}
    colours.update((r, REASON_COLOURS[i % len(REASON_COLOURS)]) for i, r in enumerate(REASONS))
    colours.update((r, GREYS[i % len(GREYS)]) for i, r in enumerate(extra))
    return colours


def failures_chart(stacks: Sequence[Stack], reasons: Sequence[str]) -> FailuresChart:
    """A layer for success and for each reason (in `reasons` order) that some stack has episodes of."""
    colours = reason_colours(reasons)
    layers = []
    for name in ["success", *reasons]:
        counts = tuple(dict(s.segments).get(name, 0) for s in stacks)
        if any(counts):
            shares = tuple(100 * k / s.n if s.n else 0.0 for k, s in zip(counts, stacks, strict=True))
            layers.append(Layer(name, colours[name], counts, shares))
    return FailuresChart(tuple(stacks), tuple(f"{s.label}  (n={s.n})" for s in stacks), tuple(layers))


def speed_panel(title: str, bars: Sequence[Bar], text: str, colours: Mapping[str, str]) -> SpeedPanel:
    return SpeedPanel(title, tuple(bars), tuple(colours.get(b.series, GREYS[0]) for b in bars),
                      tuple(text.format(b.value) for b in bars))


def speed_chart(seconds: Sequence[Bar], tokens: Sequence[Bar], colours: Mapping[str, str]) -> SpeedChart:
    """The seconds panel, and the tokens/s panel when some column timed a model."""
    panels = [speed_panel("seconds per episode (describe, plan, execute)", seconds, "{:.2f} s", colours)]
    if tokens:
        panels.append(speed_panel("completion tokens/s (prefill + decode time)", tokens, "{:.1f}", colours))
    return SpeedChart(tuple(panels))


def charts(results: Results) -> list[Chart]:
    """Every figure with data, in display order."""
    out: list[Chart] = []
    for level, title in PAPER_LEVELS:
        bars = success_bars(results, level)
        if bars:
            out.append(success_chart(results, f"success-{level}", bars, f"Success per task: {title}",
                                     PUBLISHED_NOTE))
    other = other_bars(results)
    if other:
        out.append(success_chart(results, "success-other", other,
                                 "Success per task: tasks and levels outside the paper's tables", OTHER_NOTE))
    panels = condition_bars(results)
    if panels:
        out.append(conditions_chart(panels))
    stacks = failure_stacks(results)
    if stacks:
        out.append(failures_chart(stacks, reason_order(results)))
    seconds, tokens = speed_bars(results)
    if seconds:
        out.append(speed_chart(seconds, tokens, column_colours(results)))
    return out
