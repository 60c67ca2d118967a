"""Reports on the hand-written fixture store: every number recomputed by hand, the paper's columns, files, CLI."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from nlap_local.eval.compare import leaderboard, merged_records
from nlap_local.eval.paper import PAPER_COLUMNS, PLACEMENT
from nlap_local.eval.report import load_results, tables, write_report

FIXTURE = Path(__file__).resolve().parents[2] / "fixtures" / "eval" / "records.jsonl"
M = "smollm2-135m-instruct-q4_1"


@pytest.fixture
def run_dir(tmp_path: Path) -> Path:
    shutil.copy(FIXTURE, tmp_path / "records.jsonl")
    return tmp_path


def rows_by_task(table: object) -> dict[str, tuple[str, ...]]:
    return {row[1]: row for row in table.rows}  # type: ignore[attr-defined]


# Wilson 95 % by hand (z = 1.96, z^2 = 3.8415):
#   1/1: centre (1 + 1.9207) / 4.8415 = 0.6033, half 1.96 * sqrt(3.8415 / 4) / 4.8415 = 0.3967 -> [21, 100]
#   0/1: the mirror image -> [0, 79]
#   2/3: centre (0.6667 + 0.6403) / 2.2805 = 0.5731, half 1.96 * sqrt(0.0741 + 0.1067) / 2.2805 = 0.3654 -> [21, 94]
#   1/3: centre 0.4269, half 0.3654 -> [6, 79];  3/3: centre 0.7193, half 0.2807 -> [44, 100]
#   1/4: centre (0.25 + 0.4802) / 1.9604 = 0.3725, half 1.96 * sqrt(0.0469 + 0.0600) / 1.9604 = 0.3269 -> [5, 70]
#   0/4: high 2 * 0.4802 / 1.9604 = 0.4899 -> [0, 49];  1/2: centre 0.5, half 0.4055 -> [9, 91]
def test_placement_table_matches_a_hand_computation(run_dir: Path) -> None:
    results, _ = load_results(run_dir)
    placement = tables(results)[0]
    assert placement.header == ("#", "task", f"{M} cot", f"{M} no_cot", "oracle", *PAPER_COLUMNS)
    rows = rows_by_task(placement)
    assert rows["visual_manipulation"][2:5] == ("100 [21-100] n=1", "0 [0-79] n=1", "100 [21-100] n=1")
    assert rows["rotate"][2:5] == ("67 [21-94] n=3", "33 [6-79] n=3", "100 [44-100] n=3")
    assert rows["follow_order"][2:5] == ("-", "-", "-")
    # the paper's average is the unweighted mean of per-task rates: (1 + 2/3) / 2 and (0 + 1/3) / 2
    assert rows["average"][2:5] == ("83 (2 of 12 tasks)", "17 (2 of 12 tasks)", "100 (2 of 12 tasks)")


def test_novel_and_other_tables_match_a_hand_computation(run_dir: Path) -> None:
    results, _ = load_results(run_dir)
    novel, other = tables(results)[1:3]
    assert rows_by_task(novel)["follow_motion"][2:4] == ("25 [5-70] n=4", "0 [0-49] n=4")
    assert rows_by_task(novel)["average"][2:4] == ("25 (1 of 3 tasks)", "0 (1 of 3 tasks)")
    assert other.title == "Other tasks and levels"
    assert [row[:5] for row in other.rows] == [("9", "twist", "L4", "50 [9-91] n=2", "0 [0-66] n=2")]


def test_the_paper_columns_are_rendered_as_published(run_dir: Path) -> None:
    results, _ = load_results(run_dir)
    placement, novel = tables(results)[:2]
    for paper_row in PLACEMENT:
        assert rows_by_task(placement)[paper_row.task][-4:] == tuple(str(r) for r in paper_row.rates)
    assert rows_by_task(placement)["average"][-4:] == ("87", "80", "32", "59")
    assert rows_by_task(novel)["same_texture"][-4:] == ("95", "80", "3", "71")
    assert rows_by_task(novel)["average"][-4:] == ("32", "38", "1", "29")


def test_outputs_table_counts_invalid_outputs_reasons_tokens_and_speed(run_dir: Path) -> None:
    results, _ = load_results(run_dir)
    outputs = {row[0]: row for row in tables(results)[-1].rows}
    # cot: 10 episodes, 5 successes, 1 invalid; 200 completion tokens over 1 + 4 s of model time each
    header = tables(results)[-1].header
    one_episode, sweep = header.index("tokens/s (one episode)"), header.index("tokens/s (sweep)")
    cot = outputs[f"{M} cot"]
    assert cot[1:8] == ("10", "50 %", "0 of 5", "10 %", "task_check_failed 2, wrong_object_moved 2, no_valid_plan 1",
                        "1000", "200")
    assert (cot[one_episode], cot[-1]) == ("40.0", "5.50")
    assert outputs[f"{M} no_cot"][1:5] == ("10", "10 %", "0 of 1", "30 %")
    assert outputs[f"{M} no_cot"][5] == "wrong_object_moved 4, no_valid_plan 3, nothing_picked 2"
    assert outputs[f"{M} no_cot"][one_episode] == "20.0"
    # the fixture's episodes overlap in time (5.5 s each, finishing 1-2 s apart): the sweep made more than one
    # episode's speed, and more episodes per hour than one at a time would
    assert float(cot[sweep]) > 200 / 5.5 and float(cot[header.index("episodes/h")]) > 3600 / 5.5
    assert outputs["oracle"][one_episode] == "-"


def test_wall_shares_split_the_time_among_the_episodes_in_flight() -> None:
    from nlap_local.eval.aggregate import wall_shares

    def record(total: float, end: int | None) -> dict[str, object]:
        finished = None if end is None else f"2026-12-13T10:00:{end:02d}+00:00"
        return {"seconds": {"total": total}, "finished_at": finished}

    # A runs 0-10 s, B 2-6 s beside it, C 18-20 s alone; D has no finish time and keeps its own seconds
    shares = wall_shares([record(10, 10), record(4, 6), record(2, 20), record(3, None)])
    assert shares == pytest.approx([2 + 4 / 2 + 4, 4 / 2, 2, 3])
    assert sum(shares[:3]) == pytest.approx(12)  # the time something ran: 0-10 and 18-20
    assert wall_shares([record(5, 5), record(5, 10)]) == pytest.approx([5, 5])  # one at a time: its own seconds


def _record(seed: int, success: bool, steps: int, planned: int) -> dict[str, object]:
    actions = [{"primitive": "pick_place"}] * planned
    return {"model": M, "condition": "cot+anchored", "describer": "ground_truth", "task": "rotate", "level": "L1",
            "seed": seed, "success": success, "steps": steps, "plan": {"reasoning": [], "actions": actions}}


def test_outputs_table_and_csv_count_successes_reached_before_the_plans_end(tmp_path: Path) -> None:
    from nlap_local.eval.aggregate import aggregate

    # solved at step 1 of 3 (early), at its last step, a failure that stopped early, a record with no plan
    records = [_record(0, True, 1, 3), _record(1, True, 2, 2), _record(2, False, 1, 3),
               {**_record(3, True, 1, 0), "plan": None}]
    results = aggregate(records)
    row = tables(results)[-1].rows[0]
    assert row[2:4] == ("75 %", "1 of 3")
    (tmp_path / "records.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records), encoding="utf-8")
    write_report(tmp_path, plots=False, html=False)
    with (tmp_path / "results.csv").open(encoding="utf-8") as handle:
        (csv_row,) = csv.DictReader(handle)
    assert (csv_row["successes"], csv_row["early_successes"]) == ("3", "1")


def test_results_csv_holds_the_counts_and_wilson_bounds(run_dir: Path) -> None:
    write_report(run_dir, plots=False, html=False)
    with (run_dir / "results.csv").open(encoding="utf-8") as handle:
        rows = {(r["task"], r["model"], r["condition"]): r for r in csv.DictReader(handle)}
    rotate = rows[("rotate", M, "cot")]
    assert (rotate["episodes"], rotate["successes"], rotate["invalid_outputs"]) == ("3", "2", "0")
    assert float(rotate["ci_low"]) == pytest.approx(0.2077, abs=2e-4)
    assert float(rotate["ci_high"]) == pytest.approx(0.9385, abs=2e-4)
    assert rows[("twist", M, "no_cot")]["failure_reasons"] == "no_valid_plan=2"
    assert len(rows) == 10  # 4 task-levels x 2 conditions, and the oracle on 2 tasks


def test_report_files_and_figures(run_dir: Path) -> None:
    made = write_report(run_dir, html=False)  # report.html has its own tests (test_html.py)
    text = (run_dir / "report.md").read_text(encoding="utf-8")
    assert "## Placement generalization (L1)" in text and "## Novel task generalization (L4)" in text
    assert "| 3 | rotate | 67 [21-94] n=3 |" in text and "## Figures" in text
    assert "![success-L1](plots/success-L1.png)" in text and "[success-L1.pdf](plots/success-L1.pdf)" in text
    plots = [Path(p).name for p in made["plots"]]
    assert plots == ["success-L1.png", "success-L4.png", "success-other.png", "conditions.png", "failures.png",
                     "speed.png"]
    assert all(Path(p).with_suffix(".pdf").is_file() for p in made["plots"])
    assert "html" not in made["files"] and not (run_dir / "report.html").exists()


def test_compare_leaderboard_with_cot_gain(run_dir: Path) -> None:
    table = leaderboard(merged_records([run_dir]))
    rows = {row[0]: row for row in table.rows}
    assert table.header[:4] == ("model / condition", "L1 %", "L4 %", "mean %")
    assert [row[0] for row in table.rows] == ["oracle", f"{M} cot", f"{M} no_cot"]
    # L4 mean over follow_motion 1/4 and twist 1/2 = 37.5; overall (83.3 + 37.5) / 2 = 60.4
    assert rows[f"{M} cot"][1:4] == ("83", "38", "60")
    # 5/10 vs 1/10: Newcombe: 0.4 - sqrt(0.2634^2 + 0.3042^2) = -0.002, 0.4 + sqrt(0.2634^2 + 0.0821^2) = 0.676
    assert rows[f"{M} cot"][4] == "+40 [-0, +68]"
    assert rows[f"{M} no_cot"][4] == ""


def test_report_and_compare_cli_print_one_json_document(run_dir: Path) -> None:
    done = subprocess.run([sys.executable, "-m", "nlap_local", "report", str(run_dir), "--json", "--no-html"],
                          capture_output=True, text=True, check=True, timeout=120)
    document = json.loads(done.stdout)
    assert document["tables"][0]["title"] == "Placement generalization (L1)"
    assert Path(document["files"]["report"]).is_file()
    done = subprocess.run([sys.executable, "-m", "nlap_local", "compare", str(run_dir), str(run_dir), "--json"],
                          capture_output=True, text=True, check=True, timeout=120)
    assert len(json.loads(done.stdout)["rows"]) == 3  # the same run twice is not double counted


def test_report_on_a_folder_without_records_is_a_short_error(tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, "-m", "nlap_local", "report", str(tmp_path)], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 1 and "no records.jsonl" in done.stderr and "Traceback" not in done.stderr
