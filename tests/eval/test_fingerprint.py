"""Records say what produced them, and a resume refuses a cell whose settings changed (or reruns it on request)."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

from nlap_local.backends.protocol import GenerationRequest
from nlap_local.backends.scripted import ScriptedBackend
from nlap_local.core.errors import NlapError
from nlap_local.eval.compare import leaderboard, merged_records, mixing
from nlap_local.eval.fingerprint import Fingerprints, changes, fingerprint
from nlap_local.eval.run import SettingsChanged, run_sweep, store_for
from nlap_local.eval.store import RECORD_SCHEMA, RecordStore
from nlap_local.eval.sweep import SweepConfig, cells, validate
from nlap_local.perception import DESCRIBERS
from nlap_local.perception.noisy import NOISE_STREAM, Noisy
from nlap_local.tasks.rotate import Rotate

MODEL = "smollm2-135m-instruct-q4_1"
REPLY = "no plan"


class Recorder:
    """A factory of scripted backends that keeps every request, to see the settings a model was asked with."""

    def __init__(self) -> None:
        self.requests: list[GenerationRequest] = []

    def __call__(self, model: str) -> ScriptedBackend:
        def reply(request: GenerationRequest) -> str:
            self.requests.append(request)
            return REPLY

        return ScriptedBackend(reply, model_id=model)


def sweep(**overrides: object) -> SweepConfig:
    fields: dict[str, object] = {"tasks": ("rotate", "visual_manipulation"), "episodes": 2,
                                 "models": (MODEL, "oracle"), "conditions": ("cot",), "transcripts": False,
                                 "workers": 1}
    return validate(SweepConfig(**{**fields, **overrides}))  # type: ignore[arg-type]


def test_a_record_carries_schema_fingerprint_settings_decoding_and_packages(tmp_path: Path) -> None:
    run_sweep(sweep(), tmp_path, progress=False, factory=Recorder())
    records = store_for(tmp_path).load().records
    model = next(r for r in records if r["model"] == MODEL)
    assert model["schema"] == RECORD_SCHEMA == 2
    assert re.fullmatch(r"fp1-[0-9a-f]{16}", model["fingerprint"])
    assert model["fingerprint"] == fingerprint(model["settings"])
    assert set(model["settings"]) == {"fingerprint_version", "task_version", "task_code", "describer",
                                      "model_sha256", "backend", "decoding", "prompt"}
    assert model["settings"]["backend"] == "llama_cpp" and len(model["settings"]["model_sha256"]) == 64
    assert model["decoding"] == model["settings"]["decoding"] == {"temperature": 0.0, "top_p": 1.0, "top_k": 0,
                                                                  "max_tokens": 1024, "seed": 0}
    assert model["task_version"] == 1 and len(model["task_code"]) == 12
    assert "numpy" in model["packages"] and "pybullet" in model["packages"]
    oracle = next(r for r in records if r["model"] == "oracle")
    assert set(oracle["settings"]) == {"fingerprint_version", "task_version", "task_code"}
    saved = json.loads((tmp_path / "sweep.json").read_text())
    assert saved["schema"] == RECORD_SCHEMA and "pybullet" in saved["packages"]


def test_a_changed_max_tokens_is_refused_then_rerun_changed_redoes_exactly_those_cells(tmp_path: Path) -> None:
    first = Recorder()
    run_sweep(sweep(), tmp_path, progress=False, factory=first)
    before = store_for(tmp_path).load().records
    assert {r.sampling.max_tokens for r in first.requests} == {1024}
    edited = sweep(max_tokens=512)
    with pytest.raises(SettingsChanged) as refused:
        run_sweep(edited, tmp_path, progress=False, factory=Recorder())
    message = refused.value.message
    assert "4 finished episode(s)" in message and "decoding.max_tokens: 1024 -> 512 (4 cells)" in message
    assert "--out" in refused.value.hint and "--rerun-changed" in refused.value.hint
    assert store_for(tmp_path).load().records == before  # nothing ran, nothing was written
    again = Recorder()
    result = run_sweep(edited, tmp_path, progress=False, factory=again, rerun_changed=True)
    assert result.rerun_changed == result.ran == 4 and len(again.requests) == 4  # the model cells; not the oracle
    assert {r.sampling.max_tokens for r in again.requests} == {512}
    loaded = store_for(tmp_path).load()
    assert len(loaded.records) == len(before) == 8 and loaded.duplicates == 4
    assert {r["decoding"]["max_tokens"] for r in loaded.records if r["model"] == MODEL} == {512}
    assert run_sweep(edited, tmp_path, progress=False, factory=Recorder()).ran == 0  # now it resumes cleanly


def test_a_task_version_bump_is_a_changed_setting(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    config = sweep(tasks=("rotate",), models=("oracle",))
    run_sweep(config, tmp_path, progress=False)
    monkeypatch.setattr(Rotate, "version", 2)
    with pytest.raises(SettingsChanged, match=r"task_version: 1 -> 2 \(2 cells\)"):
        run_sweep(config, tmp_path, progress=False)


def test_records_from_before_fingerprints_are_changed_cells(tmp_path: Path) -> None:
    config = sweep(tasks=("rotate",), models=("oracle",), episodes=1)
    run_sweep(config, tmp_path, progress=False)
    store = store_for(tmp_path)
    [record] = store.load().records
    old = {k: v for k, v in record.items() if k not in ("schema", "fingerprint", "settings")}
    store.path.write_text(json.dumps(old) + "\n")
    with pytest.raises(SettingsChanged, match="written before fingerprints"):
        run_sweep(config, tmp_path, progress=False)


def test_settings_that_do_not_change_outputs_do_not_change_the_fingerprint() -> None:
    base = sweep()
    same = sweep(workers=2, transcripts=True, gifs=True, name="other")
    for cell in cells(base):
        assert Fingerprints(base).of(cell) == Fingerprints(same).of(cell)
    hotter = sweep(temperature=0.7, sampling_seed=3)
    model_cell = next(c for c in cells(base) if c.model == MODEL)
    lines = changes(Fingerprints(base).settings(model_cell), Fingerprints(hotter).settings(model_cell))
    assert lines == ["decoding.seed: 0 -> 3", "decoding.temperature: 0.0 -> 0.7"]
    wider = sweep(n_ctx=8192)  # a larger KV buffer may round attention differently: a model cell's setting
    assert changes(Fingerprints(base).settings(model_cell), Fingerprints(wider).settings(model_cell)) == [
        "n_ctx: (unset) -> 8192"]


def test_the_store_keeps_the_last_record_of_a_cell_in_first_seen_order(tmp_path: Path) -> None:
    store = RecordStore(tmp_path / "records.jsonl")
    cell = {"task": "t", "level": "L1", "model": "m", "condition": "c", "describer": "d"}
    store.append({**cell, "seed": 0, "n": 1})
    store.append({**cell, "seed": 1, "n": 2})
    store.append({**cell, "seed": 0, "n": 3})
    loaded = store.load()
    assert [(r["seed"], r["n"]) for r in loaded.records] == [(0, 3), (1, 2)] and loaded.duplicates == 1


def test_compare_refuses_mixed_schemas_and_flags_mixed_task_versions(tmp_path: Path,
                                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    run_sweep(sweep(tasks=("rotate",), models=("oracle",), episodes=1), a, progress=False)
    monkeypatch.setattr(Rotate, "version", 2)
    run_sweep(sweep(tasks=("rotate",), models=("oracle",), episodes=1, first_seed=1), b, progress=False)
    records = merged_records([a, b])
    [note] = mixing(records)
    assert note.startswith("rotate: records of v1 code") and "(a)" in note and "v2 code" in note and "(b)" in note
    assert "Mixed records, compare with care" in leaderboard(records).note
    store = store_for(b)
    [record] = store.load().records
    store.path.write_text(json.dumps({k: v for k, v in record.items() if k != "schema"}) + "\n")
    with pytest.raises(NlapError, match=r"different schemas \(schema 1: b; schema 2: a\)"):
        merged_records([a, b])


NOISY = "noisy:p_texture=0.5,p_shape=0.5,sigma=40"


def test_a_noisy_sweep_with_options_differs_from_ground_truth_and_says_which_options(tmp_path: Path) -> None:
    recorder = Recorder()
    config = sweep(tasks=("visual_manipulation",), models=(MODEL, "perfect-text"),
                   describers=("ground_truth", "noisy:sigma=40,p_shape=0.5,p_texture=0.5"))
    assert config.describers == ("ground_truth", NOISY)  # one label per configuration, options in declared order
    run_sweep(config, tmp_path, progress=False, factory=recorder)
    records = store_for(tmp_path).load().records
    assert {r["describer"] for r in records} == {"ground_truth", NOISY}
    for record in records:
        options = record["settings"]["describer"]
        if record["describer"] == NOISY:
            assert options == {"p_texture": 0.5, "p_shape": 0.5, "p_drop": 0.0, "sigma": 40.0,
                               "sigma_rotation": 0.0, "base": "ground_truth", "preset": "",
                               "provenance": {"noise_stream": NOISE_STREAM}}
        else:
            assert options == {"rotation": None}
    # two seeds x two describers: four different scenes read (noisy text equal to the truth would give two)
    assert len(recorder.requests) == 4 and len({r.messages[-1].content for r in recorder.requests}) == 4
    fingerprints = {r["describer"]: r["fingerprint"] for r in records if r["model"] == MODEL and r["seed"] == 0}
    assert fingerprints["ground_truth"] != fingerprints[NOISY]


@dataclass(frozen=True)
class Tunable(Noisy):
    """The noisy describer as first written."""


@dataclass(frozen=True)
class TunableLater(Noisy):
    """The same describer after its default position noise changed."""

    sigma: float = 4.0


def test_a_describer_default_that_changes_under_the_same_label_is_refused(tmp_path: Path) -> None:
    with DESCRIBERS.registered("tunable", "tests.eval.test_fingerprint:Tunable"):
        config = sweep(tasks=("rotate",), models=("perfect-text",), describers=("tunable:p_shape=0.2",))
        run_sweep(config, tmp_path, progress=False)
        assert run_sweep(config, tmp_path, progress=False).ran == 0
    with (DESCRIBERS.registered("tunable", "tests.eval.test_fingerprint:TunableLater"),
          pytest.raises(SettingsChanged, match=r"describer.sigma: 0.0 -> 4.0 \(2 cells\)")):
        run_sweep(config, tmp_path, progress=False)


def test_mixing_checks_each_bench_against_its_own_code() -> None:
    """The original VIMA-Bench's records carry its source hash, not a kit task version: one run over both
    benches is not mixed, and two sources of the original are."""
    kit = {"task": "rotate", "bench": "kit", "task_version": 1, "task_code": "abc", "_run": "r", "model": "oracle"}
    original = {"task": "rotate", "bench": "vimabench", "settings": {"bench_source": "19e8d5a82f9c" + "0" * 52},
                "_run": "r", "model": "oracle"}
    assert mixing([kit, original]) == []
    other_source = {**original, "settings": {"bench_source": "ffff" * 16}, "_run": "s"}
    assert mixing([kit, original, other_source]) == [
        "rotate on vimabench: records of source 19e8d5a82f9c (r) and source ffffffffffff (s)"]
