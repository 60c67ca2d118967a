"""Conformance over the task table x levels: determinism, prompts, success at build, the oracle solves it."""

from __future__ import annotations

import re
from dataclasses import asdict

import pytest

from nlap_local.tasks import TASK_IDS, get_task
from nlap_local.tasks.pools import LEVEL_TASKS
from nlap_local.tasks.spec import PLACEHOLDER, ImageSegment

ALL_PAIRS = [(t, lv) for lv in ("L1", "L2", "L3", "L4") for t in TASK_IDS if t in LEVEL_TASKS[lv]]
ORACLE_SEEDS = (0, 1, 2)


@pytest.mark.parametrize(("task", "level"), ALL_PAIRS)
def test_same_seed_same_episode_and_seeds_differ(task: str, level: str) -> None:
    t = get_task(task)
    a, b = t.sample(7, level), t.sample(7, level)
    assert a == b and asdict(a) == asdict(b)
    others = [t.sample(s, level) for s in range(8, 12)]
    assert any(o.objects != a.objects for o in others)


@pytest.mark.parametrize(("task", "level"), ALL_PAIRS)
def test_prompt_placeholders_match_assets_and_name_real_objects(task: str, level: str) -> None:
    t = get_task(task)
    for seed in range(3):
        spec = t.sample(seed, level)
        prompt = spec.prompt
        tokens = set(PLACEHOLDER.findall(prompt.text))
        assert tokens == {a.name for a in prompt.assets}
        assert "{" not in PLACEHOLDER.sub("", prompt.text) and "}" not in PLACEHOLDER.sub("", prompt.text)
        assert [s.name for s in prompt.segments if isinstance(s, ImageSegment)] == PLACEHOLDER.findall(prompt.text)
        keys = {o.key for o in spec.objects}
        for asset in prompt.assets:
            assert asset.kind in ("object", "scene")
            assert len(asset.objects) == 1 if asset.kind == "object" else len(asset.objects) >= 1
            for obj in asset.objects:
                assert obj.key in keys or obj.key.startswith("prompt_"), (asset.name, obj.key)
        for goal in spec.goals:
            assert goal.obj in keys
            assert all(tg.of is None or tg.of in keys for tg in goal.targets)
        assert set(spec.distractors) <= keys
        assert spec.step_budget == t.oracle_max_steps + 2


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


@pytest.mark.parametrize(("task", "level"), ALL_PAIRS)
def test_not_done_at_build_and_the_oracle_succeeds(task: str, level: str) -> None:
    t = get_task(task)
    for seed in ORACLE_SEEDS:
        spec = t.sample(seed, level)
        with t.build(spec) as episode:
            assert not episode.result.success and not episode.result.failure, episode.result
            actions = episode.run_oracle()
            assert episode.result.success, (seed, episode.result)
            assert 1 <= len(actions) <= spec.step_budget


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
