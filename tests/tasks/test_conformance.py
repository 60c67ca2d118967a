"""Conformance over the task registry with `check_task` (metadata, determinism, prompts, the oracle solves it)."""

from __future__ import annotations

import re
from dataclasses import replace

import pytest

from nlap_local.tasks import TASK_IDS, get_task
from nlap_local.tasks.base import Draw
from nlap_local.tasks.check import CHECKS, check_task
from nlap_local.tasks.rotate import Rotate
from nlap_local.tasks.spec import EpisodeSpec

ORACLE_SEEDS = (0, 1, 2)


@pytest.mark.parametrize("task", TASK_IDS)
def test_every_task_passes_check_task(task: str) -> None:
    report = check_task(task, seeds=ORACLE_SEEDS)
    assert {r.check for r in report.results} == set(CHECKS)
    assert {r.level for r in report.results if r.level} == set(get_task(task).levels)
    assert report.ok, "\n".join(f"{r.check} {r.level} seed {r.seed}: {r.detail}" for r in report.failures)


class _Broken(Rotate):
    """Rotate with a wrong version and a prompt whose placeholder has no asset."""

    version = 0

    def generate(self, draw: Draw, seed: int) -> EpisodeSpec:
        spec = super().generate(draw, seed)
        return replace(spec, prompt=replace(spec.prompt, text=spec.prompt.text + " Then {missing}."))


def test_check_task_reports_what_is_wrong() -> None:
    report = check_task(_Broken(), levels=["L1", "L4"], seeds=(0,), simulate=False)
    messages = {(r.check, r.level): r.detail for r in report.failures}
    assert "version must be an integer >= 1, not 0" in messages[("metadata", None)]
    assert "placeholders ['dragged_obj', 'missing'] but assets ['dragged_obj']" in messages[("prompt", "L1")]
    assert "does not exist at L4" in messages[("metadata", "L4")]
    assert not report.ok and ("oracle", "L1") not in messages


class _Narrow(Rotate):
    levels = ("L1",)


class _Shuffled(Rotate):
    levels = ("L2", "L1")


def test_check_task_compares_levels_with_the_registered_class() -> None:
    [narrow] = [r.detail for r in check_task(_Narrow(), seeds=(0,), simulate=False).failures]
    assert narrow == "its levels ('L1',) are not its registered class's ('L1', 'L2', 'L3')"
    [shuffled] = [r.detail for r in check_task(_Shuffled(), seeds=(0,), simulate=False).failures]
    assert shuffled == "its levels ('L2', 'L1') are not some of L1, L2, L3, L4 in that order"


def test_prompt_templates_verbatim() -> None:
    texts = {t: get_task(t).sample(0, get_task(t).levels[0]).prompt.text for t in TASK_IDS}
    assert texts["visual_manipulation"] == "Put the {dragged_obj_1} into the {base_obj}."
    assert texts["twist"].startswith('"Twist" is defined as rotating object a specific angle. For examples: From ')
    assert re.fullmatch(r"Rotate the \{dragged_obj\} (30|60|90|120|150) degrees\.", texts["rotate"])
    assert texts["follow_order"] == "Stack objects in this order {frame_0} {frame_1} {frame_2}."
    assert re.fullmatch(r"Sweep (any|one|two|three|all) \{swept_obj\} into \{bounds\} without exceeding "
                        r"\{constraint\}\.", texts["sweep_without_exceeding"])
    assert re.fullmatch(r"First put \{dragged_obj\} into \{base_obj\} then put the object that was previously at "
                        r"its (north|south|west|east) into the same \{base_obj\}\.", texts["manipulate_old_neighbor"])
    adj = [get_task("novel_adj").sample(s, "L1").prompt.text for s in range(12)]
    assert any("Put the less " in a for a in adj) and any("Put the less " not in a for a in adj)
    assert all(re.search(r"Put the (less )?(daxer|blicker|modier|kobar) \{dragged_obj\} into the \{base_obj\}\.$", a)
               for a in adj)
    noun = texts["novel_noun"]
    assert re.fullmatch(r"This is a (\w+) \{(dragged_obj_1|base_obj)\}\. This is a (\w+) \{(dragged_obj_1|base_obj)\}\. "
                        r"Put a (\w+) into a (\w+)\.", noun)


def test_prompt_assets_render_with_body_maps() -> None:
    t = get_task("rearrange")
    spec = t.sample(3, "L1")
    with t.build(spec) as episode:
        assets = episode.render_prompt()
        scene = assets["scene"]
        assert scene.kind == "scene"
        seen = set(scene.images["top"].segm.flatten().tolist())
        assert set(scene.bodies) <= seen
        assert {o.key for o in scene.bodies.values()} <= {o.key for o in spec.objects}
        current = episode.scene_objects()
        assert set(current) <= set(episode.render_views()["top"].segm.flatten().tolist())


def test_oracle_actions_replay_through_the_same_path() -> None:
    t = get_task("twist")
    spec = t.sample(5, "L1")
    with t.build(spec) as first:
        actions = first.run_oracle()
        assert first.result.success
    with t.build(spec) as again:
        results = again.run(actions)
        assert results[-1].success and len(results) == len(actions)
        assert again.step(actions[0]) == results[-1]  # once done, further steps change nothing
