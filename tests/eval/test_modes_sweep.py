"""Our modes in a sweep (scripted backend): their records, self-consistency's requests in flight, the report's
"(ours)" columns beside the paper's conditions."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from nlap_local.backends.protocol import GenerationRequest
from nlap_local.backends.scripted import ScriptedBackend
from nlap_local.eval.report import write_report
from nlap_local.eval.run import run_sweep, store_for
from nlap_local.eval.sweep import SweepConfig, validate

MODEL = "smollm2-135m-instruct-q4_1"
CONDITIONS = ("cot", "cot+anchored+matching", "cot+sc3")
VOLATILE = ("seconds", "finished_at", "parallel", "transcript", "settings", "fingerprint")


def reply(request: GenerationRequest) -> str:
    return f"no plan, sample {request.sampling.seed}"  # differs per sample, so the vote sees three answers


def sweep(parallel: int = 1) -> SweepConfig:
    return validate(SweepConfig(tasks=("rotate", "visual_manipulation"), episodes=1, models=(MODEL,),
                                conditions=CONDITIONS, parallel=parallel))


def records(run: Path, parallel: int) -> dict[tuple[str, str], dict[str, Any]]:
    backends: list[ScriptedBackend] = []

    def factory(model: str) -> ScriptedBackend:
        backends.append(ScriptedBackend(reply, model_id=model, sequences=parallel))
        return backends[-1]

    run_sweep(sweep(parallel), run, progress=False, factory=factory)
    out = {(r["task"], r["condition"]): r for r in store_for(run).load().records}
    assert sum(len(b.requests) for b in backends) == 2 * (1 + 1 + 3)  # per task: cot, the mode, 3 samples
    return out


def test_mode_records_say_which_modes_ran_and_how_the_rules_were_enforced(tmp_path: Path) -> None:
    got = records(tmp_path, parallel=1)
    paper, ours, voted = (got[("rotate", c)] for c in CONDITIONS)
    assert paper["modes"] == {"anchor": "none", "matching": "none", "samples": 1}
    assert paper["constraint"] == {"enforced_by": "none", "rules": "none"}
    assert ours["modes"] == {"anchor": "id", "matching": "after", "samples": 1}
    assert ours["constraint"]["rules"] == "checked after"  # a scripted backend enforces nothing
    assert voted["modes"]["samples"] == 3 and voted["vote"] == {"winner": 0, "votes": 0, "valid": 0, "samples": 3,
                                                               "distinct": 0}
    assert voted["completion_tokens"] == sum(len(reply_of(k).split()) for k in range(3))  # summed over samples
    assert paper["prompt_hash"] != ours["prompt_hash"]
    write_report(tmp_path)
    report = (tmp_path / "report.md").read_text()
    assert f"{MODEL} cot+anchored+matching (ours)" in report and f"{MODEL} cot (ours)" not in report
    assert "not the paper's protocol" in report


def reply_of(seed: int) -> str:
    return f"no plan, sample {seed}"


def test_samples_in_flight_give_the_records_of_one_at_a_time(tmp_path: Path) -> None:
    one = records(tmp_path / "one", parallel=1)
    four = records(tmp_path / "four", parallel=4)
    strip = {k: {f: v for f, v in r.items() if f not in VOLATILE} for k, r in one.items()}
    assert strip == {k: {f: v for f, v in r.items() if f not in VOLATILE} for k, r in four.items()}
