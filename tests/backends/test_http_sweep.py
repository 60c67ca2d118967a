"""`nlap eval` on the HTTP backend against a stub server (no model): each fault fails one episode; the key leaks nowhere."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from nlap_local.eval import run as eval_run
from nlap_local.eval.store import RecordStore
from nlap_local.policy import execute

from .fault_server import fault_stub
from .test_http_faults import KEY

MODEL = "smollm2-135m-instruct-q4_1"  # any catalog id: the stub stands in for it, no file is needed
RETRIES = 4  # the HTTP backend's default: one attempt and three retries


def sweep(run: Path, base_url: str, episodes: int) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "NLAP_OPENAI_BASE_URL": base_url, "NLAP_OPENAI_API_KEY": KEY, "NLAP_OPENAI_TIMEOUT": "5"}
    command = [sys.executable, "-m", "nlap_local", "eval", "--model", MODEL, "--backend", "openai_http",
               "--tasks", "rotate", "--episodes", str(episodes), "--condition", "cot", "--out", str(run), "--json"]
    return subprocess.run(command, capture_output=True, text=True, env=env, timeout=180, check=False)


def files_holding(folder: Path, text: str) -> list[str]:
    return [str(p) for p in folder.rglob("*") if p.is_file() and text.encode() in p.read_bytes()]


def test_each_fault_fails_one_episode_and_the_sweep_completes(tmp_path: Path) -> None:
    script = (["garbage"] + ["status:429:0"] * RETRIES + ["endless_body"] + ["status:500"] * RETRIES
              + ["drop"] * RETRIES + ['ok:{"actions": []}'])
    run = tmp_path / "run"
    with fault_stub(script) as stub:
        done = sweep(run, stub.base_url, 6)
    assert done.returncode == 0, done.stderr
    assert stub.script == [] and len(stub.seen) == len(script)  # every retry happened, none more
    assert set(stub.authorizations) == {f"Bearer {KEY}"}
    records = {r["seed"]: r for r in RecordStore(run / "records.jsonl").load().records}
    summary = json.loads(done.stdout)
    assert sorted(records) == list(range(6)) and summary["ran"] == 6 and summary["backend_failures"] == 5
    assert "5 of those episodes failed in the model's backend" in done.stderr
    kinds = {seed: r["plan_error"].split(":")[0] for seed, r in records.items()}
    assert kinds == {0: "backend bad_response", 1: "backend rate_limited", 2: "backend timeout",
                     3: "backend server_error", 4: "backend connection", 5: "does not match the plan schema at actions"}
    for seed in range(5):
        record = records[seed]
        assert record["reason"] == "backend_error" and not record["success"] and not record["valid_plan"]
        assert record["finish_reason"] == "error" and record["raw_output"] == "" and record["steps"] == 0
    assert records[5]["reason"] == "no_valid_plan"  # the model answered: an ordinary episode again
    assert "backend_error 5" in (run / "report.md").read_text(encoding="utf-8")
    # the 500s echoed the Authorization header back; nothing written or printed may hold the key
    assert (run / "report.html").is_file() and files_holding(run, KEY) == []
    assert KEY not in done.stdout and KEY not in done.stderr


def test_a_refused_connection_fails_its_episodes_and_the_sweep_completes(tmp_path: Path) -> None:
    import socket

    with socket.socket() as probe:  # a port nobody listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    run = tmp_path / "run"
    done = sweep(run, f"http://127.0.0.1:{port}/v1", 1)
    assert done.returncode == 0, done.stderr
    (record,) = RecordStore(run / "records.jsonl").load().records
    assert record["reason"] == "backend_error" and record["plan_error"].startswith("backend connection")
    assert "gave up after 4 attempts" in record["detail"]


def test_a_wrong_api_key_stops_the_sweep_with_a_hint(tmp_path: Path) -> None:
    run = tmp_path / "run"
    with fault_stub(["status:401"] * 10) as stub:
        done = sweep(run, stub.base_url, 3)
    assert done.returncode == 1 and len(stub.seen) == 1  # not retried, not tried again per episode
    assert "HTTP 401" in done.stderr and "Check the API key" in done.stderr and "Traceback" not in done.stderr
    assert KEY not in done.stderr and files_holding(run, KEY) == []
    assert RecordStore(run / "records.jsonl").load().records == ()


def test_the_sweep_counts_the_reason_the_planner_writes() -> None:
    assert eval_run.BACKEND_ERROR == execute.BACKEND_ERROR


def test_retry_errors_runs_the_outage_episodes_again_and_only_those(tmp_path: Path) -> None:
    import socket

    with socket.socket() as probe:  # a port nobody listens on: every episode fails in the backend
        probe.bind(("127.0.0.1", 0))
        dead = f"http://127.0.0.1:{probe.getsockname()[1]}/v1"
    run = tmp_path / "run"
    assert sweep(run, dead, 2).returncode == 0
    assert [r["reason"] for r in RecordStore(run / "records.jsonl").load().records] == ["backend_error"] * 2
    with fault_stub(['ok:{"actions": []}'] * 2) as stub:
        plain = sweep(run, stub.base_url, 2)  # a resume without the flag: the outage records stand
        assert plain.returncode == 0 and json.loads(plain.stdout)["ran"] == 0 and stub.seen == []
        env = {**os.environ, "NLAP_OPENAI_BASE_URL": stub.base_url, "NLAP_OPENAI_API_KEY": KEY}
        retried = subprocess.run([sys.executable, "-m", "nlap_local", "eval", "--resume", str(run), "--retry-errors",
                                  "--json", "--no-report"], capture_output=True, text=True, env=env, timeout=180)
    assert retried.returncode == 0, retried.stderr
    summary = json.loads(retried.stdout)
    assert summary["ran"] == summary["retried"] == 2 and len(stub.seen) == 2
    assert "running again 2 episode(s) whose model server failed them" in retried.stderr
    loaded = RecordStore(run / "records.jsonl").load()
    assert [r["reason"] for r in loaded.records] == ["no_valid_plan"] * 2 and loaded.duplicates == 2
