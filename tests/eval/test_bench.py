"""The benchmarks' machinery: reuse counting (checked against a real sweep), the episode bench, bench all."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from nlap_local.backends.catalog import DEFAULT_MODEL, ModelEntry
from nlap_local.benchmarks.reuse import condition_major, floor, in_order, sweep_prompts
from nlap_local.cli.output import markdown_table
from nlap_local.eval.sweep import SweepConfig, validate

SHARED_EXAMPLE_TASKS = ("rearrange_then_restore", "rotate", "follow_motion")  # follow_motion shows the first's example


def nlap(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "nlap_local", *args], capture_output=True, text=True,
                          env={**os.environ, **(env or {})}, timeout=600, check=False)


def test_in_order_counts_all_but_the_shared_prefix_and_always_the_last_token() -> None:
    prompts = [[1, 2, 3, 4], [1, 2, 3, 5, 6], [1, 2, 3, 5, 6], [9]]
    count = in_order(prompts)
    assert (count.total, count.evaluated) == (15, 4 + 2 + 1 + 1)


def test_floor_is_the_token_trie_size() -> None:
    prompts = [[1, 2, 3], [7, 8], [1, 2, 4], [1, 2, 3]]  # trie: 1-2-3, 1-2-4, 7-8
    assert floor(prompts).evaluated == 6
    assert floor(prompts).evaluated <= in_order(sorted(prompts)).evaluated


@pytest.fixture(scope="module")
def tokenizer(default_model: ModelEntry):  # type: ignore[no-untyped-def]
    from nlap_local.backends.llamacpp import LlamaTokenizer

    loaded = LlamaTokenizer.from_entry(default_model)
    yield loaded
    loaded.close()


def test_run_order_evaluates_as_few_tokens_as_any_prefix_cache(tokenizer) -> None:  # type: ignore[no-untyped-def]
    config = validate(SweepConfig(tasks=SHARED_EXAMPLE_TASKS, episodes=2, models=(DEFAULT_MODEL,)))
    run = in_order(sweep_prompts(config, DEFAULT_MODEL, tokenizer.tokenize_prompt))
    best = floor(sweep_prompts(config, DEFAULT_MODEL, tokenizer.tokenize_prompt))
    earlier = in_order(sweep_prompts(config, DEFAULT_MODEL, tokenizer.tokenize_prompt, order=condition_major))
    assert run.total == best.total == earlier.total
    assert run.evaluated < earlier.evaluated
    assert run.evaluated <= best.evaluated * 1.01  # the one-token re-evaluation per prompt is the only excess


def test_predicted_reuse_matches_a_real_sweep(tokenizer, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from nlap_local.eval.run import run_sweep, store_for

    config = validate(SweepConfig(tasks=("rearrange_then_restore", "follow_motion"), episodes=1, conditions=("cot",),
                                  models=(DEFAULT_MODEL,), max_tokens=12, transcripts=False, workers=1))
    run_sweep(config, tmp_path, progress=False)
    records = store_for(tmp_path).load().records
    prompts = sweep_prompts(config, DEFAULT_MODEL, tokenizer.tokenize_prompt)
    assert [r["prompt_tokens"] for r in records] == [len(p) for p in prompts]
    measured = sum(r["prompt_tokens"] - r["prompt_tokens_reused"] for r in records)
    assert measured == in_order(prompts).evaluated


def test_bench_episode_replays_each_episode_on_raw_llama(default_model: ModelEntry, tmp_path: Path) -> None:
    config = tmp_path / "tiny.toml"
    config.write_text(textwrap.dedent("""
        tasks = ["visual_manipulation"]
        episodes = 2
        conditions = ["zero_shot"]  # no example: the shortest prompt
        max_tokens = 24
    """))
    fast = nlap("bench", "episode", "--config", str(config), "--episodes", "2", "--repeats", "2", "--json")
    assert fast.returncode == 0, fast.stderr
    result = json.loads(fast.stdout)
    assert [(r["task"], r["seed"]) for r in result["rows"]] == [("visual_manipulation", 0), ("visual_manipulation", 1)]
    first, second = result["rows"]
    assert first["evaluated"] == first["prompt_tokens"] and second["evaluated"] < second["prompt_tokens"]
    assert all(r["raw_s"] > 0 and r["wall_s"] >= r["llm_s"] > 0 for r in result["rows"])
    assert len(result["wall_over_raw_per_pass"]) == 2 and result["median"]["wall_over_raw"] > 0
    step = nlap("bench", "episode", "--config", str(config), "--episodes", "1", "--repeats", "1", "--no-fast-forward",
                "--json")
    assert step.returncode == 0, step.stderr
    assert json.loads(step.stdout)["forced_tokens"] == 0 and result["forced_tokens"] > 0


def test_bench_throughput_times_the_slice_with_k_in_flight_and_keeps_each_result(default_model: ModelEntry,
                                                                                   tmp_path: Path) -> None:
    config = tmp_path / "tiny.toml"
    config.write_text(textwrap.dedent("""
        tasks = ["visual_manipulation"]
        episodes = 2  # one task: the second prompt evaluates only its scene
        conditions = ["zero_shot"]
        max_tokens = 24
    """))
    saved = tmp_path / "saved"
    args = ["bench", "throughput", "--model", default_model.id, "--parallel", "1,2", "--episodes", "2",
            "--config", str(config), "--save", str(saved), "--json"]
    done = nlap(*args)
    assert done.returncode == 0, done.stderr
    results = json.loads(done.stdout)["results"]
    assert [r["parallel"] for r in results] == [1, 2] and all(r["episodes"] == 2 for r in results)
    for r in results:
        assert r["wall_s"] > 0 and r["raw_s"] > 0 and r["episodes_per_hour"] > 0 and 0 <= r["solved"] <= 2
        assert r["prompt_tokens_evaluated"] < r["prompt_tokens"]  # the held prefix is shared, at K = 2 too
    assert sorted(p.name for p in saved.iterdir()) == [f"{default_model.id}-k1.json", f"{default_model.id}-k2.json"]
    again = nlap(*args)  # the saved results are reused, not measured again
    assert "reusing" in again.stderr and json.loads(again.stdout)["results"] == results
    # The invariant mode at K = 2 alone: its texts equal K = 1's in tests/backends/test_batch_invariant.py and
    # in the sweeps of tests/eval/test_real_model_sweeps.py; here the bench's files and rows are the subject.
    at_two = [a if a != "1,2" else "2" for a in args]
    invariant = nlap(*at_two, "--batch-invariant", "--no-raw-for", default_model.id)  # the replay is timed above
    assert invariant.returncode == 0, invariant.stderr
    [two] = json.loads(invariant.stdout)["results"]
    assert two["batch_invariant"] and len(two["outputs"]) == 2 and all(two["outputs"].values())
    assert two["rows"]["padding"] > two["rows"]["decode"] > 0  # 8 rows a step for 2 sequences: 6 are padding
    assert (saved / f"{default_model.id}-k2-invariant.json").is_file()
    # K = 2's invariant result reused, then guessing 2 tokens a step: the same texts
    guessing = nlap(*at_two, "--batch-invariant", "--speculate", "2")
    assert guessing.returncode == 0, guessing.stderr
    plain, lookup = json.loads(guessing.stdout)["results"]
    assert plain == two and lookup["speculate"] == 2 and lookup["outputs"] == two["outputs"]
    assert "raw_s" not in lookup and lookup["rows"]["draft"] >= lookup["drafts_accepted"] >= 0
    assert (saved / f"{default_model.id}-k2-invariant-lookup2.json").is_file()


def test_bench_throughput_keeps_results_of_several_passes_apart_and_reuses_them(tmp_path: Path) -> None:
    """`--repeats N` results are saved as -rN, so a one-pass result is never reused for them (no model runs)."""
    def result(k: int, wall: float, raw: float) -> dict[str, object]:
        return {"model": "m", "parallel": k, "batch_invariant": False, "speculate": 0, "wall_s": wall,
                "raw_s": raw, "wall_over_raw": round(wall / raw, 4), "episodes_per_hour": 3600 * 4 / wall,
                "completion_tokens_per_s": 10.0, "solved": 1, "episodes": 4, "outputs": {"a": "1"},
                "rows": {"prefill": 1, "decode": 1, "padding": 0, "draft": 0}, "row_shares": {}, "peak_rss_mb": 9.0}
    saved = tmp_path / "saved"
    saved.mkdir()
    for k, wall in ((1, 200.0), (4, 100.0)):
        (saved / f"m-k{k}-r2.json").write_text(json.dumps(result(k, wall, wall / 1.02)))
    args = ["bench", "throughput", "--model", "m", "--parallel", "1,4", "--repeats", "2", "--save", str(saved)]
    done = nlap(*args)
    assert done.returncode == 0, done.stderr
    assert done.stderr.count("reusing") == 2 and "m-k4-r2.json" in done.stderr
    [row] = [line for line in done.stdout.splitlines() if "│ fast │ 4 " in line]
    assert "2.00x" in row and "1.020" in row  # the speed-up over K = 1 and kit / raw of those passes
    assert [r["parallel"] for r in json.loads(nlap(*args, "--json").stdout)["results"]] == [1, 4]
    bad = nlap("bench", "throughput", "--model", "m", "--repeats", "0")
    assert bad.returncode == 2 and "--repeats" in bad.stderr


def test_bench_all_writes_machine_commands_and_tables(tmp_path: Path) -> None:
    out = tmp_path / "B.md"
    out.write_text("# Benchmarks\n\n## `nlap bench fuzz`\n\nan earlier fuzz table\n\n## `nlap bench sim`\n\nstale\n")
    done = nlap("bench", "all", "--only", "sim", "--out", str(out))
    assert done.returncode == 0, done.stderr
    text = out.read_text()
    assert "| nproc | " in text and "| CPU | " in text
    assert "## `nlap bench sim`" in text and "| build + both renders |" in text and "stale" not in text
    sim = text[text.index("bench sim`"):text.index("## `nlap bench fuzz`")]
    assert re.search(r"_\d+ s; \d{4}-\d\d-\d\d \d\d:\d\d UTC, [\d.]+ \(\w+", sim)  # when and at which revision
    # --only replaces its own section and keeps the others, in `make bench` order
    assert "an earlier fuzz table" in text and text.index("bench sim`") < text.index("bench fuzz`")
    # a section another command wrote (the mutation run's) stays, after the benchmarks
    out.write_text(text + "\n## `make mutation`\n\nthe mutation scores\n")
    again = nlap("bench", "all", "--only", "sim", "--out", str(out))
    assert again.returncode == 0, again.stderr
    assert out.read_text().rstrip().endswith("## `make mutation`\n\nthe mutation scores")
    bad = nlap("bench", "all", "--only", "nope")
    assert bad.returncode == 2 and "unknown benchmark nope" in bad.stderr


def test_a_full_bench_run_keeps_only_the_sections_other_commands_wrote(tmp_path: Path) -> None:
    from nlap_local.cli.bench_all import _kept

    out = tmp_path / "B.md"
    out.write_text("# Benchmarks\n\n## `nlap bench sim`\n\nsim\n\n## `make mutation`\n\nscores\n")
    assert _kept(out, ()) == {"make mutation": "## `make mutation`\n\nscores\n"}
    assert sorted(_kept(out, ("fuzz",))) == ["make mutation", "nlap bench sim"]
    assert _kept(tmp_path / "none.md", ()) == {}


def test_markdown_table_escapes_pipes() -> None:
    assert markdown_table("T", ["a", "b"], [["x|y", None]]).splitlines() == ["**T**", "", "| a | b |", "|---|---|",
                                                                             "| x\\|y |  |"]


def test_bench_stages_catches_every_perfect_answer_up_through_each_stage(default_model: ModelEntry) -> None:
    from nlap_local.tasks import TASK_IDS

    done = nlap("bench", "stages", "--model", default_model.id, "--seeds", "1", "--json")
    assert done.returncode == 0, done.stderr  # a stage that refused a perfect answer would fail the run
    result = json.loads(done.stdout)
    stages = {a["task"]: len(a["compile_ms"]) for a in result["answers"]}
    assert sorted(stages) == sorted(TASK_IDS)
    assert all(len(a["replay_ms"]) == len(a["compile_ms"]) and a["first_ms"] > 0 for a in result["answers"])
    assert min(stages.values()) >= 2  # the table closes, then the action: each tightens the grammar
    assert stages["rearrange_then_restore"] > stages["visual_manipulation"]  # more actions, more stages
    assert result["summary"]["stage_count"] == sum(stages.values())


def test_bench_stages_refuses_a_condition_whose_grammar_has_one_stage() -> None:
    done = nlap("bench", "stages", "--condition", "cot", "--tasks", "rotate")
    assert done.returncode == 2 and "none of our staged modes" in done.stderr
    closed = nlap("bench", "stages", "--condition", "cot+anchored+closed", "--tasks", "rotate")
    assert closed.returncode == 2 and "not a one-shot NLaP plan" in closed.stderr
