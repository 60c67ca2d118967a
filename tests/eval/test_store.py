"""The record store: durable appends, resume keys, torn tails cut off, damage reported."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from nlap_local.eval.store import RecordStore, StoreError, cell_key


def record(seed: int, **extra: object) -> dict[str, object]:
    return {"task": "rotate", "level": "L1", "seed": seed, "model": "m", "condition": "cot",
            "describer": "ground_truth", "success": seed % 2 == 0, **extra}


def test_append_then_load_round_trips(tmp_path: Path) -> None:
    store = RecordStore(tmp_path / "run" / "records.jsonl")
    for seed in range(3):
        store.append(record(seed, raw_output="ünïcode"))
    loaded = store.load()
    assert [r["seed"] for r in loaded.records] == [0, 1, 2]
    assert loaded.records[0]["raw_output"] == "ünïcode"
    assert store.done_keys() == {cell_key(record(s)) for s in range(3)}


def test_torn_last_line_is_cut_and_redone(tmp_path: Path) -> None:
    store = RecordStore(tmp_path / "records.jsonl")
    store.append(record(0))
    store.append(record(1))
    whole = store.path.read_bytes()
    store.path.write_bytes(whole + json.dumps(record(2)).encode()[:25])  # killed mid-write
    report = store.load()
    assert [r["seed"] for r in report.records] == [0, 1] and report.torn_tail_bytes == 25
    assert store.path.read_bytes() == whole  # repaired: the next append starts on a fresh line
    store.append(record(2))
    assert [r["seed"] for r in store.load().records] == [0, 1, 2]


def test_a_later_record_of_a_cell_supersedes_the_earlier_one(tmp_path: Path) -> None:
    store = RecordStore(tmp_path / "records.jsonl")
    store.append(record(0, success=True))
    store.append(record(0, success=False))  # what `nlap eval --rerun-changed` appends
    report = store.load()
    assert report.duplicates == 1 and len(report.records) == 1 and report.records[0]["success"] is False


def test_damaged_middle_line_names_file_and_line(tmp_path: Path) -> None:
    store = RecordStore(tmp_path / "records.jsonl")
    store.append(record(0))
    with store.path.open("ab") as handle:
        handle.write(b"{not json}\n")
    store.append(record(1))
    with pytest.raises(StoreError, match=r"records\.jsonl:2: not a JSON record"):
        store.load()


def test_records_need_their_cell_fields_and_finite_numbers(tmp_path: Path) -> None:
    store = RecordStore(tmp_path / "records.jsonl")
    with pytest.raises(StoreError, match="lacks the cell fields seed"):
        store.append({k: v for k, v in record(0).items() if k != "seed"})
    with pytest.raises(ValueError):
        store.append(record(0, seconds=float("nan")))
    assert not store.path.exists() or store.load().records == ()


def test_sigkill_between_appends_loses_nothing_written(tmp_path: Path) -> None:
    path = tmp_path / "records.jsonl"
    script = textwrap.dedent(f"""
        import os, signal
        from nlap_local.eval.store import RecordStore
        store = RecordStore(__import__("pathlib").Path({str(path)!r}))
        for seed in range(5):
            store.append({{"task": "t", "level": "L1", "seed": seed, "model": "m", "condition": "c",
                           "describer": "d", "blob": "x" * 100000}})
            if seed == 2:
                os.kill(os.getpid(), signal.SIGKILL)
    """)
    result = subprocess.run([sys.executable, "-c", script], check=False, timeout=60)
    assert result.returncode == -9
    assert [r["seed"] for r in RecordStore(path).load().records] == [0, 1, 2]
    assert os.path.getsize(path) == path.read_bytes().rfind(b"\n") + 1
