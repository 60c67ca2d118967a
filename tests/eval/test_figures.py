"""The report's figures on the fixture store: their data (no drawing) checked against the report's tables
and a hand computation; the drawn files, their formats and byte-identical reruns."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from nlap_local.eval.aggregate import Results, aggregate
from nlap_local.eval.figure_data import (
    BASELINE_SERIES,
    GREYS,
    PALETTE,
    PAPER_FILLS,
    PAPER_NLAP,
    PAPER_NO_COT,
    REASON_COLOURS,
    SUCCESS_COLOUR,
    ConditionsChart,
    FailuresChart,
    Fill,
    SpeedChart,
    SuccessChart,
    charts,
    condition_bars,
    condition_label,
    failure_stacks,
    other_bars,
    speed_bars,
    success_bars,
)
from nlap_local.eval.figures import figures, fixed_style, write_figures
from nlap_local.eval.report import tables
from nlap_local.eval.stats import wilson_interval

FIXTURE = Path(__file__).resolve().parents[2] / "fixtures" / "eval" / "records.jsonl"
M = "smollm2-135m-instruct-q4_1"
PAPER_HEADERS = {PAPER_NLAP: "NLaP", PAPER_NO_COT: "NLaP w/o CoT"}
STEMS = ("success-L1", "success-L4", "success-other", "conditions", "failures", "speed")


def fixture_results() -> Results:
    return aggregate(json.loads(line) for line in FIXTURE.read_text(encoding="utf-8").splitlines() if line)


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Path]]:
    folder = tmp_path_factory.mktemp("figures") / "plots"
    return folder, write_figures(fixture_results(), folder)


def values(bars: list[Any]) -> dict[tuple[str, str], tuple[float, tuple[float, float] | None]]:
    return {(b.group, b.series): (round(100 * b.value, 1), b.interval) for b in bars}


def test_the_fixture_gives_each_figure_as_png_and_pdf(written: tuple[Path, list[Path]]) -> None:
    from PIL import Image

    folder, pngs = written
    assert [p.name for p in pngs] == [f"{s}.png" for s in STEMS]  # display order
    expected = sorted(f"{stem}.{suffix}" for stem in STEMS for suffix in ("png", "pdf"))
    assert sorted(p.name for p in folder.iterdir()) == expected
    for png in pngs:
        with Image.open(png) as image:
            assert image.format == "PNG"
            assert 700 <= image.size[0] <= 4000 and 400 <= image.size[1] <= 2000, (png.name, image.size)
        assert png.with_suffix(".pdf").read_bytes().startswith(b"%PDF-")


def test_reruns_give_byte_identical_files_whatever_the_user_style(written: tuple[Path, list[Path]],
                                                                  tmp_path: Path) -> None:
    import matplotlib

    first, _ = written
    with matplotlib.rc_context({"font.size": 20, "axes.facecolor": "red", "lines.linewidth": 5,
                                "pdf.fonttype": 3, "savefig.dpi": 300}):
        write_figures(fixture_results(), tmp_path)
        assert matplotlib.rcParams["font.size"] == 20  # the user's settings are back afterwards
    for path in sorted(first.iterdir()):
        assert (tmp_path / path.name).read_bytes() == path.read_bytes(), path.name
    pdf = (first / "speed.pdf").read_bytes()
    assert b"/CreationDate" not in pdf and b"/Producer" not in pdf and b"/Creator" not in pdf
    assert b"Software" not in (first / "speed.png").read_bytes()


def test_success_bars_are_the_report_tables_rates_beside_the_papers() -> None:
    results = fixture_results()
    placement, novel, other = tables(results)[:3]
    bars = values(success_bars(results, "L1"))
    assert bars == {
        ("visual_manipulation", f"{M} cot"): (100.0, wilson_interval(1, 1)),
        ("visual_manipulation", f"{M} no_cot"): (0.0, wilson_interval(0, 1)),
        ("visual_manipulation", "oracle"): (100.0, wilson_interval(1, 1)),
        ("visual_manipulation", PAPER_NLAP): (100.0, None),
        ("visual_manipulation", PAPER_NO_COT): (93.0, None),
        ("rotate", f"{M} cot"): (66.7, wilson_interval(2, 3)),
        ("rotate", f"{M} no_cot"): (33.3, wilson_interval(1, 3)),
        ("rotate", "oracle"): (100.0, wilson_interval(3, 3)),
        ("rotate", PAPER_NLAP): (93.0, None),
        ("rotate", PAPER_NO_COT): (93.0, None),
    }
    # each of our bars reads as the table's cell ("67 [21-94] n=3"), each published bar as its column
    for table, level in ((placement, "L1"), (novel, "L4")):
        rows = {row[1]: dict(zip(table.header, row, strict=True)) for row in table.rows}
        for bar in success_bars(results, level):
            cell = rows[bar.group][PAPER_HEADERS.get(bar.series, bar.series)]
            if bar.interval is None:
                assert cell == f"{100 * bar.value:.0f}"
            else:
                low, high = bar.interval
                assert cell == f"{100 * bar.value:.0f} [{100 * low:.0f}-{100 * high:.0f}] n={bar.n}"
    assert values(success_bars(results, "L4")) == {
        ("follow_motion", f"{M} cot"): (25.0, wilson_interval(1, 4)),
        ("follow_motion", f"{M} no_cot"): (0.0, wilson_interval(0, 4)),
        ("follow_motion", PAPER_NLAP): (12.0, None),
        ("follow_motion", PAPER_NO_COT): (0.0, None),
    }
    assert values(other_bars(results)) == {("twist (L4)", f"{M} cot"): (50.0, wilson_interval(1, 2)),
                                            ("twist (L4)", f"{M} no_cot"): (0.0, wilson_interval(0, 2))}
    assert other.rows[0][3:5] == ("50 [9-91] n=2", "0 [0-66] n=2")


def test_condition_bars_are_the_papers_average_with_a_pooled_interval() -> None:
    panels = condition_bars(fixture_results())
    assert list(panels) == ["L1", "L4"]
    # L1: cot (1/1 + 2/3) / 2, no_cot (0/1 + 1/3) / 2 over 4 pooled episodes each; the oracle 4/4
    assert values(panels["L1"]) == {(M, "cot"): (83.3, wilson_interval(3, 4)),
                                    (M, "no_cot"): (16.7, wilson_interval(1, 4)),
                                    ("oracle", BASELINE_SERIES): (100.0, wilson_interval(4, 4))}
    # L4: follow_motion 1/4 and twist 1/2 -> 37.5 (as `nlap compare`'s "38"), pooled 2 of 6
    assert values(panels["L4"]) == {(M, "cot"): (37.5, wilson_interval(2, 6)),
                                    (M, "no_cot"): (0.0, wilson_interval(0, 6))}


def test_condition_labels_mark_our_modes() -> None:
    assert condition_label("cot") == "cot" and condition_label("no_cot") == "no_cot"
    assert condition_label("cot+anchored") == "cot+anchored (ours)"
    assert condition_label("-") == BASELINE_SERIES


def test_failure_segments_add_up_to_the_episodes_in_taxonomy_order() -> None:
    results = fixture_results()
    stacks = {s.label: s for s in failure_stacks(results)}
    assert list(stacks) == [f"{M} cot", f"{M} no_cot", "oracle"]
    assert stacks[f"{M} cot"].segments == (("success", 5), ("no_valid_plan", 1), ("wrong_object_moved", 2),
                                           ("task_check_failed", 2))
    assert stacks[f"{M} no_cot"].segments == (("success", 1), ("no_valid_plan", 3), ("nothing_picked", 2),
                                              ("wrong_object_moved", 4))
    assert stacks["oracle"].segments == (("success", 4),)
    for column in results.column_list():
        stack = stacks[column.label]
        assert sum(k for _, k in stack.segments) == stack.n == results.columns[column].n


def test_speed_bars_match_the_outputs_table_and_leave_baselines_out_of_tokens() -> None:
    results = fixture_results()
    outputs = {row[0]: row for row in tables(results)[-1].rows}
    seconds, tokens = speed_bars(results)
    assert [b.series for b in seconds] == [f"{M} cot", f"{M} no_cot", "oracle"]
    assert all(f"{b.value:.2f}" == outputs[b.series][-1] for b in seconds)
    assert [(b.series, b.value) for b in tokens] == [(f"{M} cot", 40.0), (f"{M} no_cot", 20.0)]


def record(task: str, level: str, seed: int, model: str, condition: str, success: bool) -> dict[str, Any]:
    return {"task": task, "level": level, "seed": seed, "model": model, "condition": condition,
            "describer": "ground_truth", "success": success, "reason": None if success else "nothing_picked",
            "valid_plan": True, "prompt_tokens": 900, "completion_tokens": 0 if model == "oracle" else 120,
            "seconds": {"prefill": 0.5, "decode": 2.5, "total": 3.5}}


def test_charts_name_each_figure_its_series_fills_and_notes() -> None:
    made = {chart.stem: chart for chart in charts(fixture_results())}
    assert list(made) == list(STEMS)
    placement = made["success-L1"]
    assert isinstance(placement, SuccessChart)
    assert placement.title == "Success per task: Placement generalization (L1)"
    assert placement.series == (f"{M} cot", f"{M} no_cot", "oracle", PAPER_NLAP, PAPER_NO_COT)
    assert placement.fills == {f"{M} cot": Fill(PALETTE[0]), f"{M} no_cot": Fill(PALETTE[1]),
                               "oracle": Fill(GREYS[0]), **PAPER_FILLS}
    other = made["success-other"]
    assert isinstance(other, SuccessChart)
    assert other.series == (f"{M} cot", f"{M} no_cot")  # no published bars, no empty oracle slot
    assert "published no numbers" in other.note and "Hatched" in placement.note
    conditions = made["conditions"]
    assert isinstance(conditions, ConditionsChart)
    assert list(conditions.panels) == ["L1", "L4"] and conditions.series == ("cot", "no_cot", BASELINE_SERIES)
    assert conditions.fills == {"cot": Fill(PALETTE[0]), "no_cot": Fill(PALETTE[1]),
                                BASELINE_SERIES: Fill(GREYS[0])}
    assert "(ours)" not in conditions.note


def test_condition_charts_put_baselines_last_and_explain_our_modes() -> None:
    base = [record("rotate", "L1", 0, "oracle", "-", True),
            *(record("rotate", "L1", s, "m", c, s == 0) for s in range(2) for c in ("cot+anchored", "cot"))]
    (chart,) = [c for c in charts(aggregate(base)) if isinstance(c, ConditionsChart)]
    assert chart.series == ("cot", "cot+anchored (ours)", BASELINE_SERIES)
    assert chart.fills[BASELINE_SERIES] == Fill(GREYS[0])
    assert chart.note.endswith(" (ours): modes the paper did not have (docs/planner.md), not its protocol.")


def test_failure_layers_are_percent_of_each_column_in_fixed_colours() -> None:
    (chart,) = [c for c in charts(fixture_results()) if isinstance(c, FailuresChart)]
    assert chart.labels == (f"{M} cot  (n=10)", f"{M} no_cot  (n=10)", "oracle  (n=4)")
    assert [layer.name for layer in chart.layers] == ["success", "no_valid_plan", "nothing_picked",
                                                      "wrong_object_moved", "task_check_failed"]
    success = chart.layers[0]
    assert success.colour == SUCCESS_COLOUR
    assert (success.counts, success.shares) == ((5, 1, 4), (50.0, 10.0, 100.0))
    for i, stack in enumerate(chart.stacks):
        assert sum(layer.shares[i] for layer in chart.layers) == pytest.approx(100.0)
        assert sum(layer.counts[i] for layer in chart.layers) == stack.n
    assert all(layer.colour in REASON_COLOURS for layer in chart.layers[1:])
    # a reason outside the taxonomy is grey, and the taxonomy's colours do not move for it
    unheard = {**record("rotate", "L1", 1, "m", "cot", False), "reason": "unheard_of"}
    (odd,) = [c for c in charts(aggregate([record("rotate", "L1", 0, "m", "cot", False), unheard]))
              if isinstance(c, FailuresChart)]
    fixture_colours = {layer.name: layer.colour for layer in chart.layers}
    assert {layer.name: layer.colour for layer in odd.layers} == {
        "nothing_picked": fixture_colours["nothing_picked"], "unheard_of": GREYS[0]}


def test_speed_chart_writes_each_value_beside_its_bar() -> None:
    (chart,) = [c for c in charts(fixture_results()) if isinstance(c, SpeedChart)]
    seconds, tokens = chart.panels
    assert seconds.title.startswith("seconds per episode") and tokens.title.startswith("completion tokens/s")
    assert tokens.texts == ("40.0", "20.0")
    assert seconds.texts == tuple(f"{b.value:.2f} s" for b in seconds.bars)
    assert seconds.colours == (PALETTE[0], PALETTE[1], GREYS[0])
    assert tokens.colours == (PALETTE[0], PALETTE[1])


def png_bytes(results: Results) -> dict[str, bytes]:
    out = {}
    with fixed_style():
        for stem, figure in figures(results):
            buffer = io.BytesIO()
            figure.savefig(buffer, format="png", metadata={"Software": None})
            out[stem] = buffer.getvalue()
    return out


def test_figures_follow_the_data_and_appear_only_with_it() -> None:
    # two runs that differ only in which episodes succeeded: every success figure differs, speed does not
    base = [record("rotate", "L1", s, "m", c, s == 0) for s in range(3) for c in ("cot", "no_cot")]
    more = [record("rotate", "L1", s, "m", c, s < 2) for s in range(3) for c in ("cot", "no_cot")]
    a, b = png_bytes(aggregate(base)), png_bytes(aggregate(more))
    assert list(a) == list(b) == ["success-L1", "conditions", "failures", "speed"]
    assert a["success-L1"] != b["success-L1"] and a["conditions"] != b["conditions"]
    assert a["failures"] != b["failures"] and a["speed"] == b["speed"]
    # only runs outside the paper's tables, only baselines: no paper figures, a speed figure without tokens/s
    only = aggregate([record("rotate", "L2", s, "oracle", "-", True) for s in range(2)])
    with fixed_style():
        assert [stem for stem, _ in figures(only)] == ["success-other", "conditions", "failures", "speed"]
    assert speed_bars(only)[1] == []


def test_importing_the_report_does_not_import_matplotlib() -> None:
    code = ("import sys, nlap_local.eval.report, nlap_local.eval.figures, nlap_local.eval.figure_data; "
            "sys.exit('matplotlib' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code], timeout=120).returncode == 0
