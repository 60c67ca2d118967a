"""Sweep configuration: TOML validation with file:line errors, task sets, paper levels, cell order."""

from __future__ import annotations

from pathlib import Path

import pytest

from nlap_local.core.errors import ConfigError, NlapError, UnknownNameError
from nlap_local.eval.paper import NOVEL_TASK, PAPER_TASKS, PLACEMENT
from nlap_local.eval.sweep import (
    NO_CONDITION,
    SweepConfig,
    cells,
    load_sweep,
    resolve_tasks,
    task_levels,
    validate,
)

REPO = Path(__file__).resolve().parents[2]


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_reproduce_small_runs_the_15_paper_tasks_at_the_paper_levels() -> None:
    config = load_sweep(REPO / "configs" / "reproduce-small.toml")
    assert set(config.tasks) == set(PAPER_TASKS) and len(config.tasks) == 15
    assert set(config.conditions) == {"cot", "no_cot"}
    assert {"qwen2.5-coder-0.5b-instruct-q4_k_m", "oracle", "perfect-text"} <= set(config.models)
    assert config.parallel == 8 and config.episodes == 2  # the measured default (docs/results.md)
    assert config.batch_invariant  # a reproduction's texts do not depend on K or on the other episodes
    pairs = {(c.task, c.level) for c in cells(config)}
    assert pairs == {(r.task, "L1") for r in PLACEMENT} | {(r.task, "L4") for r in NOVEL_TASK}


def test_reproduce_follows_the_paper_protocol() -> None:
    config = load_sweep(REPO / "configs" / "reproduce.toml")
    assert set(config.tasks) == set(PAPER_TASKS) and config.episodes == 30 and config.batch_invariant


def test_every_shipped_sweep_file_loads() -> None:
    for path in [*(REPO / "configs").glob("*.toml"), *(REPO / "fixtures" / "sweeps").glob("*.toml")]:
        assert cells(load_sweep(path)), path


def test_task_sets_and_names_resolve_in_order_without_repeats() -> None:
    assert resolve_tasks(["paper"]) == PAPER_TASKS
    assert len(resolve_tasks(["all"])) == 17
    assert resolve_tasks(["3", "rotate", "same_color", "task01"]) == ("rotate", "same_texture", "visual_manipulation")
    with pytest.raises(UnknownNameError, match="rotate"):
        resolve_tasks(["rotat"])


def test_levels_paper_all_and_explicit() -> None:
    assert task_levels("rotate", ["paper"]) == ["L1"]
    assert task_levels("follow_motion", ["paper"]) == ["L4"]
    assert task_levels("rotate", ["all"]) == ["L1", "L2", "L3"]
    assert task_levels("follow_motion", ["L1"]) == []  # a novel task does not exist at L1: skipped there


def test_cells_group_model_example_condition_task_and_run_baselines_once() -> None:
    config = validate(SweepConfig(tasks=("rotate", "follow_motion"), episodes=2,
                                  models=("smollm2-135m-instruct-q4_1", "oracle"), conditions=("cot", "no_cot")))
    order = [(c.model, c.condition, c.task, c.seed) for c in cells(config)]
    model = "smollm2-135m-instruct-q4_1"
    # rotate and follow_motion show different examples: each task is one group, conditions inside it
    assert order == [(model, "cot", "rotate", 0), (model, "cot", "rotate", 1), (model, "no_cot", "rotate", 0),
                     (model, "no_cot", "rotate", 1), (model, "cot", "follow_motion", 0), (model, "cot", "follow_motion", 1),
                     (model, "no_cot", "follow_motion", 0), (model, "no_cot", "follow_motion", 1),
                     ("oracle", NO_CONDITION, "rotate", 0), ("oracle", NO_CONDITION, "rotate", 1),
                     ("oracle", NO_CONDITION, "follow_motion", 0), ("oracle", NO_CONDITION, "follow_motion", 1)]


def test_baseline_aliases_and_unknown_models_suggest() -> None:
    config = validate(SweepConfig(models=("perfect_text", "random", "oracle")))
    assert config.models == ("perfect-text", "random", "oracle")
    with pytest.raises(UnknownNameError, match="smollm2-135m-instruct-q4_1"):
        validate(SweepConfig(models=("smolm2",)))


def test_unknown_key_names_file_line_and_suggests(tmp_path: Path) -> None:
    path = write(tmp_path, 'tasks = "paper"\nepisodez = 3\n')
    with pytest.raises(ConfigError) as info:
        load_sweep(path)
    assert f"{path}:2" in str(info.value) and "'episodes'" in str(info.value)


def test_wrong_type_names_file_and_line(tmp_path: Path) -> None:
    path = write(tmp_path, 'tasks = "paper"\nepisodes = "three"\n')
    with pytest.raises(ConfigError, match=r"sweep.toml:2: 'episodes' must be an integer"):
        load_sweep(path)


def test_unknown_names_inside_a_file_name_the_file(tmp_path: Path) -> None:
    path = write(tmp_path, 'tasks = ["rotate"]\nconditions = ["cott"]\n')
    with pytest.raises(NlapError) as info:
        load_sweep(path)
    assert str(path) in str(info.value) and "'cot'" in str(info.value)


def test_a_minimal_file_takes_the_defaults(tmp_path: Path) -> None:
    config = load_sweep(write(tmp_path, 'tasks = ["rotate", "7"]\nmodels = "oracle"\nepisodes = 4\n'))
    assert config.tasks == ("rotate", "novel_noun") and config.models == ("oracle",)
    assert list(config.seeds) == [0, 1, 2, 3] and config.name == "sweep"
    assert len(cells(config)) == 8


def test_a_context_window_is_a_checked_setting_saved_only_when_given(tmp_path: Path) -> None:
    config = load_sweep(write(tmp_path, 'models = "oracle"\nn_ctx = 8192\n'))
    assert config.n_ctx == 8192 and config.to_dict()["n_ctx"] == 8192
    assert "n_ctx" not in SweepConfig().to_dict()  # flags-only folders are named by this dict's hash
    with pytest.raises(ConfigError, match=r"n_ctx must be 256 \.\. 131072, not 100"):
        load_sweep(write(tmp_path, 'models = "oracle"\nn_ctx = 100\n'))
