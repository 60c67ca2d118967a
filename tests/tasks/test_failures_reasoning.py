"""Failing verdicts of same_texture and same_shape: the distractor rule, the tolerance, the workspace, the budget."""

from __future__ import annotations

import pytest

from nlap_local.env.actions import StepResult
from nlap_local.tasks import get_task
from nlap_local.tasks.episode import Episode
from nlap_local.tasks.goals import Point, in_workspace
from nlap_local.tasks.same_texture import BOWL_EPS, DEFAULT_EPS

from .verdicts import distance, near, over_the_edge

# each task at its own level; seed 1 has a frame base at both (hollow: an object rests where it is put)
TASKS = pytest.mark.parametrize(("name", "level"), [("same_texture", "L4"), ("same_shape", "L1")])
SEED = 1
# seeds with a bowl base, whose tolerance is 0.0875 instead of 0.125
BOWL_SEEDS = pytest.mark.parametrize(("name", "level", "seed"), [("same_texture", "L4", 21), ("same_shape", "L1", 11)])


def base_point(episode: Episode) -> Point:
    """The targets' goal point: the base's settled origin."""
    return episode.state.tracker.points[0][0]


@TASKS
def test_the_distractor_put_into_the_base_fails(name: str, level: str) -> None:
    task = get_task(name)
    spec = task.sample(SEED, level)
    with task.build(spec) as episode:
        result = episode.step(episode.move_to("distractor", base_point(episode)))
        assert distance(episode, "distractor", base_point(episode)) < DEFAULT_EPS
        assert result == StepResult(False, True, "distractor 'distractor' is at the target of 'target_1'", 1)
        assert result.done


@TASKS
def test_the_distractor_just_inside_the_tolerance_of_the_base_fails(name: str, level: str) -> None:
    task = get_task(name)
    spec = task.sample(SEED, level)
    with task.build(spec) as episode:
        base = base_point(episode)
        result = episode.step(episode.move_to("distractor", near(episode, base, DEFAULT_EPS - 0.01,
                                                                 {"distractor", "base"})))
        assert DEFAULT_EPS - 0.02 < distance(episode, "distractor", base) < DEFAULT_EPS
        assert result == StepResult(False, True, "distractor 'distractor' is at the target of 'target_1'", 1)


@TASKS
def test_the_distractor_just_outside_the_tolerance_of_the_base_does_not_fail(name: str, level: str) -> None:
    task = get_task(name)
    spec = task.sample(SEED, level)
    with task.build(spec) as episode:
        base = base_point(episode)
        result = episode.step(episode.move_to("distractor", near(episode, base, DEFAULT_EPS + 0.01,
                                                                 {"distractor", "base"})))
        assert DEFAULT_EPS < distance(episode, "distractor", base) < DEFAULT_EPS + 0.02
        assert result == StepResult(False, False, "0 of 2 goals achieved", 1)


@TASKS
def test_a_target_put_onto_the_distractor_fails(name: str, level: str) -> None:
    task = get_task(name)
    spec = task.sample(SEED, level)
    with task.build(spec) as episode:
        onto = episode.poses()["distractor"]
        result = episode.step(episode.move_to("target_1", Point(onto.x, onto.y)))
        assert result == StepResult(False, True, "'target_1' was put onto distractor 'distractor'", 1)


@TASKS
def test_the_second_target_put_onto_the_distractor_fails_after_the_first_is_in(name: str, level: str) -> None:
    task = get_task(name)
    spec = task.sample(SEED, level)
    with task.build(spec) as episode:
        assert episode.step(episode.move_to("target_1", base_point(episode))) == \
            StepResult(False, False, "1 of 2 goals achieved", 1)
        onto = episode.poses()["distractor"]
        result = episode.step(episode.move_to("target_2", Point(onto.x, onto.y)))
        assert result == StepResult(False, True, "'target_2' was put onto distractor 'distractor'", 2)


@TASKS
def test_a_target_just_outside_the_tolerance_is_not_counted(name: str, level: str) -> None:
    task = get_task(name)
    spec = task.sample(SEED, level)
    assert spec.param("eps") == DEFAULT_EPS
    with task.build(spec) as episode:
        base = base_point(episode)
        result = episode.step(episode.move_to("target_1", near(episode, base, DEFAULT_EPS + 0.01,
                                                                {"target_1", "base"})))
        assert DEFAULT_EPS < distance(episode, "target_1", base) < DEFAULT_EPS + 0.02
        assert result == StepResult(False, False, "0 of 2 goals achieved", 1)


@TASKS
def test_a_target_just_inside_the_tolerance_is_counted_and_the_second_one_succeeds(name: str, level: str) -> None:
    task = get_task(name)
    spec = task.sample(SEED, level)
    with task.build(spec) as episode:
        base = base_point(episode)
        first = episode.step(episode.move_to("target_1", near(episode, base, DEFAULT_EPS - 0.01,
                                                               {"target_1", "base"})))
        assert DEFAULT_EPS - 0.02 < distance(episode, "target_1", base) < DEFAULT_EPS
        assert first == StepResult(False, False, "1 of 2 goals achieved", 1)
        second = episode.step(episode.move_to("target_2", base))
        assert second == StepResult(True, False, "all goals achieved", 2)


@BOWL_SEEDS
def test_a_target_beyond_the_bowl_tolerance_is_not_counted_though_within_the_default(name: str, level: str,
                                                                                     seed: int) -> None:
    task = get_task(name)
    spec = task.sample(seed, level)
    assert spec.object_spec("base").shape == "bowl"
    assert spec.param("eps") == BOWL_EPS
    with task.build(spec) as episode:
        base = base_point(episode)
        result = episode.step(episode.move_to("target_1", near(episode, base, BOWL_EPS + 0.01, {"target_1", "base"})))
        assert BOWL_EPS < distance(episode, "target_1", base) < DEFAULT_EPS
        assert result == StepResult(False, False, "0 of 2 goals achieved", 1)


@TASKS
def test_a_target_leaving_the_workspace_fails(name: str, level: str) -> None:
    task = get_task(name)
    spec = task.sample(SEED, level)
    with task.build(spec) as episode:
        result = episode.step(over_the_edge(episode, "target_1"))
        assert not in_workspace(episode.poses()["target_1"])
        assert result == StepResult(False, True, "'target_1' left the workspace", 1)


@TASKS
def test_one_target_in_is_not_done_and_the_budget_then_fails_it(name: str, level: str) -> None:
    task = get_task(name)
    spec = task.sample(SEED, level)
    with task.build(spec) as episode:
        results = []
        while not episode.result.done:  # keep re-placing the first target in the base: real steps, no progress
            results.append(episode.step(episode.move_to("target_1", base_point(episode))))
        assert [r.reason for r in results[:-1]] == ["1 of 2 goals achieved"] * (spec.step_budget - 1)
        assert not any(r.done for r in results[:-1])
        assert results[-1] == StepResult(False, True, f"step budget of {spec.step_budget} used up", spec.step_budget)
