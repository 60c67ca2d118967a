"""The original VIMA-Bench as a bench: its episodes on the agent's side of the line, its privileged side, reports."""

from __future__ import annotations

import base64
import math

import numpy as np
import pytest

from nlap_local.env.actions import SWEEP, Action, PlanarPose
from nlap_local.env.privileged import ObjectLabel
from nlap_local.env.view import FRONT_VIEW, NO_SEGMENT, ROLES, VIEWS, CameraImage
from nlap_local.eval.aggregate import Column
from nlap_local.eval.compare import leaderboard
from nlap_local.vimabench.client import INSTALL, VimaBenchError, vimabench_python
from nlap_local.vimabench.episode import (
    camera_images,
    check_vocabulary,
    picture_keys,
    reading_order,
    workspace_keys,
)
from tests.tasks.test_views import PLAIN, SAFE, reachable


def encoded(array: np.ndarray) -> dict[str, object]:
    return {"dtype": str(array.dtype), "shape": list(array.shape), "data": base64.b64encode(array.tobytes()).decode()}


def test_the_workers_channel_first_pictures_arrive_as_the_kits_images() -> None:
    rgb = np.arange(3 * 2 * 4, dtype=np.uint8).reshape(3, 2, 4)  # VIMA's (C, H, W)
    segm = np.array([[5, 255, 255, 6], [5, 5, 255, 255]], dtype=np.uint8)
    (front,) = camera_images({"front": {"rgb": encoded(rgb), "segm": encoded(segm)}}).values()
    assert front.rgb.shape == (2, 4, 3) and front.rgb[1, 2].tolist() == [6, 14, 22]
    assert np.array_equal(front.rgb_chw(), rgb) and np.array_equal(front.segm, segm)


def test_pictures_are_read_in_the_order_the_prompt_names_them() -> None:
    text = "Put the {dragged_obj_1} into the {base_obj}, then {frame_0}."
    assert reading_order(text, ["base_obj", "frame_0", "dragged_obj_1"]) == ["dragged_obj_1", "base_obj", "frame_0"]


def test_workspace_objects_get_readable_unique_keys() -> None:
    keys = workspace_keys({7: ("small block", "tiger"), 5: ("bowl", "red"), 6: ("small block", "tiger")})
    assert keys == {5: "bowl red", 6: "small block tiger #1", 7: "small block tiger #2"}


def test_a_picture_object_is_keyed_as_the_workspace_object_it_depicts() -> None:
    labels = {5: ("bowl", "red"), 6: ("letter M", "green"), 7: ("small block", "tiger"), 8: ("small block", "tiger")}
    keys = workspace_keys(labels)
    # the same look; a grey definition picture of the only letter M; two identical blocks in one scene; a stranger
    shown = picture_keys([(0, "bowl", "red")], labels, keys)
    assert shown == {0: ObjectLabel("bowl red", "bowl", "red", 0.0)}
    assert picture_keys([(0, "letter M", "gray")], labels, keys)[0].key == "letter M green"
    both = picture_keys([(2, "small block", "tiger"), (3, "small block", "tiger")], labels, keys)
    assert [both[2].key, both[3].key] == ["small block tiger #1", "small block tiger #2"]
    assert picture_keys([(2, "star", "red")], labels, keys)[2].key == "prompt_star red 1"


def test_an_episode_the_kits_vocabulary_cannot_name_is_refused() -> None:
    opened = {"objects": {"5": {"shape": "bowl", "texture": "red"}},
              "assets": [{"objects": [{"segm": 0, "shape": "stand", "texture": "chrome"}]}]}
    with pytest.raises(VimaBenchError, match="'chrome', 'stand'"):
        check_vocabulary(opened, {"bowl"}.__contains__, {"red"}.__contains__)


def record(bench: str, success: bool, seed: int) -> dict[str, object]:
    return {"task": "rotate", "level": "L1", "seed": seed, "model": "m", "condition": "cot",
            "describer": "ground_truth", "bench": bench, "success": success, "valid_plan": True}


def test_reports_keep_the_benches_apart_and_show_their_difference() -> None:
    records = [record("kit", True, s) for s in range(4)] + [record("vimabench", s < 1, s) for s in range(4)]
    board = leaderboard(records)
    labels = [row[0] for row in board.rows]
    assert sorted(labels) == ["m cot", "m cot on vimabench"]
    gain = board.header.index("other bench - kit (pts, 95 %)")
    by_label = {row[0]: row for row in board.rows}
    assert by_label["m cot"][gain] == ""
    assert by_label["m cot on vimabench"][gain].startswith("-75 [")  # 1 of 4 against 4 of 4
    assert Column("m", "cot", "ground_truth").bench == "kit"  # old records, without a bench, read as the kit's
    assert "other bench" not in " ".join(leaderboard(records[:4]).header)


# ----------------------------------------------------------------------- with the original installed

@pytest.fixture(scope="module")
def vimabench():  # type: ignore[no-untyped-def]
    try:
        vimabench_python()
    except VimaBenchError:
        pytest.skip(f"the original VIMA-Bench is not installed: `{INSTALL}`")
    from nlap_local.eval.benches import get_bench

    return get_bench("vimabench")


@pytest.mark.parametrize("task", ["visual_manipulation", "sweep_without_exceeding", "follow_motion"])
def test_the_originals_view_reaches_no_label_and_its_pictures_are_the_kits_layout(vimabench, task: str) -> None:
    level = vimabench.levels(task)[0]
    with vimabench.open(task, level, 3) as opened:
        view, privileged = opened.view, opened.privileged
        keys = {label.key for label in privileged.scene_labels().values()}
        for path, value in reachable(view):
            assert isinstance(value, PLAIN + SAFE) or path == "view", f"{path} is a {type(value).__name__}"
            assert not isinstance(value, ObjectLabel | PlanarPose)
            assert not (isinstance(value, str) and value in keys), f"{path} names the object key {value!r}"
        observed = view.observe()
        assert set(observed) == set(VIEWS) and observed[FRONT_VIEW].rgb.shape == (128, 256, 3)
        objects = set(privileged.scene_labels())
        assert set(np.unique(observed[FRONT_VIEW].segm)) <= objects | {NO_SEGMENT}
        assert set(np.unique(observed[FRONT_VIEW].segm)) & objects  # the objects are in view
        names = [p.name for p in view.prompt.pictures]
        assert [view.prompt.text.find("{" + n + "}") for n in names] == sorted(view.prompt.text.find("{" + n + "}")
                                                                            for n in names)
        assert {p.role for p in view.prompt.pictures} <= set(ROLES)
        assert all(isinstance(i, CameraImage) for p in view.prompt.pictures for i in p.views.values())
        assert (view.facts.primitive == SWEEP) == task.startswith("sweep")
        assert view.facts.step_budget == vimabench.facts(task).step_budget  # the original's and the kit's agree


def test_an_action_on_nothing_holds_nothing_and_the_budget_ends_the_episode(vimabench) -> None:
    with vimabench.open("visual_manipulation", "L1", 0) as opened:
        view, privileged = opened.view, opened.privileged
        empty = PlanarPose(0.74, -0.49)  # a corner of the table: no object there
        assert privileged.probe(empty.x, empty.y) == -1
        before = privileged.poses()
        result = view.step(Action(empty, PlanarPose(0.3, 0.0)))
        assert not result.executed and not result.done and "held nothing" in result.reason
        after = privileged.poses()
        assert max(math.dist((p.x, p.y), (after[k].x, after[k].y)) for k, p in before.items()) < 1e-3
        assert view.steps_taken == 1
        while not view.result.done:
            view.step(Action(empty, PlanarPose(0.3, 0.0)))
        assert view.result.failure and view.steps_taken == view.facts.step_budget
        assert f"step budget of {view.facts.step_budget} used up" in view.result.reason
        assert view.step(Action(empty, empty)) == view.result  # done: a no-op


def test_its_oracle_runs_on_a_copy_and_solves_it_through_the_view(vimabench) -> None:
    with vimabench.open("rotate", "L1", 1) as opened:
        view, privileged = opened.view, opened.privileged
        before = privileged.poses()
        run = privileged.oracle_run()
        assert run.success and len(run.actions) == 1 and privileged.poses() == before  # the episode is as it was
        (step,) = run.actions
        assert privileged.probe(step.action.start.x, step.action.start.y) == step.target
        assert abs(step.action.end.yaw - step.action.start.yaw) > math.radians(20)  # rotate turns the object
        result = view.step(step.action)
        assert result.success and result.executed and result.step == 1


@pytest.mark.parametrize("task", ["visual_manipulation", "rearrange", "sweep_without_exceeding", "novel_noun"])
def test_perfect_text_solves_the_originals_episodes_through_the_planner_path(vimabench, task: str) -> None:
    from nlap_local.eval.rollout import run_episode

    run = run_episode(task, "L1", 0, None, bench="vimabench")
    assert run.outcome.success, run.outcome.detail
    assert run.oracle_success is True


def test_the_kits_front_camera_model_maps_the_originals_boxes_to_their_poses(vimabench) -> None:
    from nlap_local.benchmarks.camera_map import MappingErrors, measure_episode

    errors = MappingErrors("vimabench")
    for seed in range(3):
        measure_episode("vimabench", "same_shape", "L1", seed, errors)
    boxes = [e for shape, found in errors.by_shape.items() if "block" in shape and shape != "L-shaped block"
             for e in found]
    assert len(boxes) >= 3 and max(boxes) < 0.003  # the same camera: boxes land within 3 mm


def test_a_sweep_over_both_benches_records_each_and_resumes(vimabench, tmp_path) -> None:  # type: ignore[no-untyped-def]
    import json
    import subprocess
    import sys

    def nlap(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "nlap_local", *args], capture_output=True, text=True,
                              timeout=600)

    out = tmp_path / "run"
    sweep = ("eval", "--bench", "kit", "--bench", "vimabench", "--tasks", "rotate", "--level", "L1", "--episodes",
             "1", "--model", "oracle", "--model", "perfect-text", "--out", str(out))
    done = nlap(*sweep)
    assert done.returncode == 0, done.stderr[-2000:]
    records = [json.loads(line) for line in (out / "records.jsonl").read_text().splitlines()]
    assert sorted((r["bench"], r["model"], r["success"]) for r in records) == [
        ("kit", "oracle", True), ("kit", "perfect-text", True), ("vimabench", "oracle", True),
        ("vimabench", "perfect-text", True)]
    original = next(r for r in records if r["bench"] == "vimabench")
    assert len(original["settings"]["bench_source"]) == 64  # which original ran, in the fingerprint
    assert "on vimabench" in (out / "report.md").read_text()
    again = nlap(*sweep)
    assert again.returncode == 0 and "4 of 4 episodes already done" in again.stderr
    oracle = nlap("oracle", "--bench", "vimabench", "--tasks", "rotate", "--episodes", "1", "--json")
    assert oracle.returncode == 0, oracle.stderr[-2000:]
    assert json.loads(oracle.stdout)["results"][0]["successes"] == 1


def test_the_learned_describer_reads_the_originals_renders_object_for_object(vimabench) -> None:  # type: ignore[no-untyped-def]
    """Trained on the kit's renders only, it still finds every object ground truth lists on the original (the
    masks are the original's segmentation), and names the shapes of a plain episode."""
    pytest.importorskip("torch")
    from nlap_local.benchmarks.describers import measure

    measured = measure("learned", [600000], ["visual_manipulation"], bench_name="vimabench")
    assert measured.episodes == len(vimabench.levels("visual_manipulation")) and measured.images > 0
    assert measured.aligned == measured.images
    scene = measured.groups["scene"]
    # 7 of 9 with the shipped weights; 91.6 % of the original's workspace shapes over every task (docs/vimabench.md)
    assert scene.matched >= 3 * measured.episodes and scene.shape / scene.matched >= 0.75
