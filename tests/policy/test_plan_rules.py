"""Our modes' rules on a hand-made episode: the exact schemas, positions, allowed moves and rewritten plans."""

from __future__ import annotations

import json
from dataclasses import replace
from typing import Any

from nlap_local.env.view import CONSTRAINT, DESTINATION, MOVED
from nlap_local.policy import plan_rules as pr
from nlap_local.policy.plan_rules import CLEAR_RADIUS, Picture, PlanRules, anchored_plan

# objects 1 (moved), 2 (the base), 3 (another); a scene picture of 5 and 6 showing a place at (700, 300)
RULES = PlanRules(anchor="id", matching="none", reasoning="field", primitive="pick_and_place", step_budget=3,
                  scene_ids=(1, 2, 3), centres=((1, 100, 200), (2, 300, 400), (3, 500, 600)),
                  places=((700, 300),), pictures=(Picture("dragged_obj"), Picture("base_obj", role=DESTINATION),
                                                  Picture("scene", (5, 6), MOVED)), moves_unnamed=False)
TABLE = {"dragged_obj": 1, "base_obj": 2, "scene": {"5": 3, "6": None}}


def pnp(target: int, start: tuple[int, int], end: tuple[int, int], kind: str = "pick_and_place") -> dict[str, Any]:
    return {"action_type": kind, "target_object_id": target, "rotation": 0,
            "from": {"x": start[0], "y": start[1]}, "to": {"x": end[0], "y": end[1]}}


def test_pictures_are_bases_when_they_show_one_object_where_things_go() -> None:
    assert Picture("b", role=DESTINATION).is_base and Picture("c", role=CONSTRAINT).is_base
    assert not Picture("m").is_base and not Picture("s", (1,), DESTINATION).is_base


def test_the_modes_describe_themselves() -> None:
    assert RULES.describe() == "anchored coordinates (id first)"
    assert replace(RULES, anchor="point", matching="first").describe() == (
        "anchored coordinates (point first) and matching table (first the reasoning)")
    assert replace(RULES, anchor="none", matching="after").describe() == "matching table (after the reasoning)"
    assert replace(RULES, anchor="none").describe() == "free coordinates"
    assert RULES.active and replace(RULES, anchor="none", matching="first").active
    assert not replace(RULES, anchor="none").active


def test_the_schema_building_blocks() -> None:
    assert pr._free() == {"type": "object", "properties": {"x": {"type": "integer", "minimum": 0, "maximum": 2048},
                                                           "y": {"type": "integer", "minimum": 0, "maximum": 1024}},
                          "required": ["x", "y"], "additionalProperties": False}
    assert pr._at((3, 4)) == {"type": "object", "properties": {"x": {"enum": [3]}, "y": {"enum": [4]}},
                              "required": ["x", "y"], "additionalProperties": False}
    assert pr._one_of([{"a": 1}]) == {"a": 1} and pr._one_of([{"a": 1}, {"b": 2}]) == {"anyOf": [{"a": 1}, {"b": 2}]}
    assert pr._pin({"a": [1], "b": None, "c": {"d": 2}}) == {
        "type": "object", "properties": {"a": {"enum": [[1]]}, "b": {"type": "null"},
                                         "c": {"type": "object", "properties": {"d": {"enum": [2]}}, "required": ["d"],
                                               "additionalProperties": False}},
        "required": ["a", "b", "c"], "additionalProperties": False}


def test_an_action_schema_fixes_its_fields_and_their_order() -> None:
    start, end = pr._at((1, 2)), pr._free()
    sweep = pr._action("sweep", {"enum": [3]}, start, end)
    assert sweep == {"type": "object", "properties": {
        "action_type": {"enum": ["sweep"]}, "target_object_id": {"enum": [3]}, "rotation": {"enum": [0]},
        "from": start, "to": end}, "required": ["action_type", "target_object_id", "rotation", "from", "to"],
        "additionalProperties": False}
    place = pr._action("pick_and_place", {"enum": [3]}, start, end, point_first=True)
    assert list(place["properties"]) == ["action_type", "from", "target_object_id", "rotation", "to"]
    assert place["required"] == list(place["properties"])
    assert place["properties"]["rotation"] == {"type": "integer", "minimum": -180, "maximum": 180}


def test_positions_follow_the_plan_and_the_earlier_rounds() -> None:
    assert RULES.positions(()) == {1: (100, 200), 2: (300, 400), 3: (500, 600)}
    moved = RULES.positions((pnp(1, (100, 200), (700, 300)), pnp(3, (500, 600), (9, 9), "sweep"),
                             {"action_type": "pick_and_place", "target_object_id": "1", "to": {"x": 0, "y": 0}}))
    assert moved == {1: (700, 300), 2: (300, 400), 3: (500, 600)}
    later = replace(RULES, put=((2, 50, 60), (9, 1, 1)))
    assert later.positions(()) == {1: (100, 200), 2: (50, 60), 3: (500, 600)}  # 9 is no scene object


def test_an_object_within_the_clear_radius_of_a_shown_place_is_in_the_way() -> None:
    assert CLEAR_RADIUS == 120
    assert RULES.in_the_way({1: (700 + 120, 300), 2: (700, 300 - 121), 3: (700 - 72, 300 + 96)}) == {1, 3}
    assert RULES.in_the_way({1: (100, 200)}) == set()


def test_without_a_table_any_scene_object_may_go_to_any_known_position() -> None:
    targets, ends = RULES.allowed(None, RULES.positions(()))
    everywhere = [(100, 200), (300, 400), (500, 600), (700, 300)]
    assert targets == [1, 2, 3] and ends == {1: everywhere, 2: everywhere, 3: everywhere}
    blocked = RULES.positions(())
    blocked[3] = (700, 350)
    seen = replace(RULES, seen=((10, 20),))
    targets, ends = seen.allowed(None, blocked)
    assert ends[3] is None and ends[1] == sorted({(100, 200), (300, 400), (500, 600), (700, 300), (700, 350), (10, 20)})


def test_the_table_names_what_moves_and_the_bases_it_may_go_to() -> None:
    matching = replace(RULES, matching="first")
    targets, ends = matching.allowed(TABLE, matching.positions(()))
    assert targets == [1, 3]  # the dragged object and the scene's object 5; 2 is the base
    assert ends == {1: [(100, 200), (300, 400), (700, 300)], 3: [(300, 400), (500, 600), (700, 300)]}
    unnamed = replace(matching, moves_unnamed=True)
    assert unnamed.allowed({"dragged_obj": None, "base_obj": 2, "scene": {}}, unnamed.positions(()))[0] == [1, 3]
    # nothing named: anything but the bases, or anything when all are bases
    assert matching.allowed({"base_obj": 2}, matching.positions(()))[0] == [1, 3]
    assert replace(matching, scene_ids=(2,), centres=((2, 300, 400),)).allowed(
        {"base_obj": 2}, {2: (300, 400)})[0] == [2]
    anywhere = replace(matching, places_unnamed=True)
    assert anywhere.allowed(TABLE, anywhere.positions(()))[1][1] == [(100, 200), (300, 400), (500, 600), (700, 300)]


def test_an_object_in_the_way_may_be_cleared_anywhere_unless_the_table_moves_it() -> None:
    matching = replace(RULES, matching="first")
    where = {1: (100, 200), 2: (300, 400), 3: (690, 310)}
    targets, ends = matching.allowed({"dragged_obj": 1, "base_obj": 2}, where)
    assert targets == [1, 3] and ends[3] is None
    targets, ends = matching.allowed({"dragged_obj": 3, "base_obj": 2}, where)
    assert targets == [3] and ends[3] == [(300, 400), (500, 600), (690, 310), (700, 300)]
    based = {"dragged_obj": 1, "base_obj": 3}  # a base in the way stays put
    assert matching.allowed(based, where)[0] == [1]


def test_the_table_schema_keys_every_picture() -> None:
    value = {"enum": [1, 2, 3, None]}
    assert RULES.table_schema() == {
        "type": "object", "properties": {"dragged_obj": value, "base_obj": value, "scene": {
            "type": "object", "properties": {"5": value, "6": value}, "required": ["5", "6"],
            "additionalProperties": False}},
        "required": ["dragged_obj", "base_obj", "scene"], "additionalProperties": False}


def test_the_plan_schema_orders_the_table_and_the_reasoning_as_the_mode_says() -> None:
    assert list(replace(RULES, matching="first").schema(None, ())["properties"]) == ["matching", "reasoning", "actions"]
    assert list(replace(RULES, matching="after").schema(None, ())["properties"]) == ["reasoning", "matching", "actions"]
    prefix = replace(RULES, reasoning="prefix").schema(None, ())
    assert list(prefix["properties"]) == ["actions"] and prefix["required"] == ["actions"]
    field = RULES.schema(None, ())
    assert field["properties"]["reasoning"] == {"type": "array", "items": {"type": "string", "minLength": 1,
                                                                            "maxLength": 200},
                                                "minItems": 1, "maxItems": 8}
    actions = field["properties"]["actions"]
    assert (actions["minItems"], actions["maxItems"]) == (1, 3) and len(actions["prefixItems"]) == 1
    assert replace(RULES, step_budget=0, min_actions=0).schema(None, ())["properties"]["actions"]["maxItems"] == 1
    done = (pnp(1, (100, 200), (300, 400)),)
    assert RULES.schema(None, done)["properties"]["actions"]["prefixItems"][0] == pr._pin(done[0])
    pinned = replace(RULES, matching="first").schema(TABLE, ())["properties"]["matching"]
    assert pinned == pr._pin(TABLE)


def test_the_next_action_is_exact_in_anchored_mode() -> None:
    item = RULES._action_item(None, ())
    branches = item["anyOf"]
    assert [b["properties"]["target_object_id"] for b in branches] == [{"enum": [1]}, {"enum": [2]}, {"enum": [3]},
                                                                       {"enum": [1, 2, 3]}]
    assert branches[0]["properties"]["from"] == pr._at((100, 200))
    assert branches[0]["properties"]["to"] == pr._one_of([pr._at(p) for p in
                                                          [(100, 200), (300, 400), (500, 600), (700, 300)]])
    assert branches[3]["properties"]["action_type"] == {"enum": ["sweep"]}
    free = replace(RULES, anchor="none")._action_item(None, ())["anyOf"][0]
    assert free["properties"]["from"] == pr._free() and free["properties"]["target_object_id"] == {"enum": [1, 2, 3]}
    only_primitive = replace(RULES, matching="first")._action_item(TABLE, ())
    assert [b["properties"]["action_type"] for b in only_primitive["anyOf"]] == [{"enum": ["pick_and_place"]}] * 2


def test_a_closed_loop_round_may_pick_where_an_object_was_put_or_is_shown() -> None:
    later = replace(RULES, put=((1, 50, 60),))
    first = later._action_item(None, ())["anyOf"][0]
    assert first["properties"]["from"] == {"anyOf": [pr._at((50, 60)), pr._at((100, 200))]}
    after = later._action_item(None, (pnp(1, (50, 60), (700, 300)),))["anyOf"][0]
    assert after["properties"]["from"] == pr._at((700, 300))  # moved by this plan: only where it is now


def test_the_finished_parts_of_a_written_answer() -> None:
    matching = replace(RULES, matching="first")
    table, actions = matching.written('{"matching": {"dragged_obj": 1}, "actions": [' + json.dumps(pnp(1, (1, 2), (3, 4))))
    assert table == {"dragged_obj": 1} and actions == (pnp(1, (1, 2), (3, 4)),)
    assert RULES.written('{"matching": {"dragged_obj": 1}, "actions": []}') == (None, ())
    assert matching.written('{"matching": [1], "actions": [1, ' + json.dumps(pnp(1, (1, 2), (3, 4))) + "]}") == (
        None, (pnp(1, (1, 2), (3, 4)),))
    prefix = replace(RULES, reasoning="prefix")
    assert prefix.written('{"actions": [' + json.dumps(pnp(1, (1, 2), (3, 4))) + "]}") == (None, ())
    assert prefix.written("why" + prefix.delimiter + '{"actions": [' + json.dumps(pnp(1, (1, 2), (3, 4))) + "]}") == (
        None, (pnp(1, (1, 2), (3, 4)),))


def test_violations_name_the_action_and_the_rules() -> None:
    good = json.dumps({"reasoning": ["r"], "actions": [pnp(1, (100, 200), (300, 400))]})
    assert RULES.violation(good) is None
    bad = json.dumps({"reasoning": ["r"], "actions": [pnp(1, (100, 200), (300, 400)), pnp(2, (1, 1), (300, 400))]})
    assert RULES.violation(bad) == (
        "action 2 (pick_and_place of id 2) is not one the anchored coordinates (id first) allow there")
    matching = replace(RULES, matching="after")
    assert matching.violation(good) == "there is no matching table"
    assert RULES.refine("") is None and RULES.refine('{"reasoning": ["r"]') is None
    assert RULES.refine(good[:-2]) is not None


def test_an_anchored_plan_starts_where_objects_are_and_ends_at_the_nearest_allowed_place() -> None:
    plan = (pnp(1, (0, 0), (690, 320)), pnp(1, (5, 5), (310, 390)), pnp(3, (0, 0), (9, 9), "sweep"),
            pnp(7, (11, 12), (13, 14)))
    # the second pick starts where the first put it; standing on the shown place it may go anywhere
    assert anchored_plan(plan, RULES, None) == (
        pnp(1, (100, 200), (700, 300)), pnp(1, (700, 300), (310, 390)), pnp(3, (0, 0), (9, 9), "sweep"),
        pnp(7, (11, 12), (13, 14)))  # an unknown id keeps its points
    assert anchored_plan((pnp(1, (0, 0), (310, 390)),), RULES, None) == (pnp(1, (100, 200), (300, 400)),)
    assert anchored_plan(plan, replace(RULES, anchor="none"), None) == plan
    blocked = replace(RULES, centres=((1, 100, 200), (2, 300, 400), (3, 700, 310)))
    assert anchored_plan((pnp(3, (0, 0), (42, 43)),), blocked, None) == (pnp(3, (700, 310), (42, 43)),)


def test_rules_for_an_episode_carry_the_facts_and_the_closed_loops_memory() -> None:
    from nlap_local.policy.plan_rules import table_pictures
    from nlap_local.tasks import get_task
    from tests.policy.helpers import load_fixture

    description, budget = load_fixture("follow_motion")
    facts = replace(get_task("follow_motion").facts, moves_unnamed=True, places_unnamed=True)
    rules = PlanRules.for_episode(description, facts, budget, anchor="id", matching="first", reasoning="prefix",
                                  min_actions=0, seen=((1, 2),), put=((3, 4, 5),))
    assert (rules.prefix_chars, rules.min_actions, rules.seen, rules.put) == (1200, 0, ((1, 2),), ((3, 4, 5),))
    assert (rules.moves_unnamed, rules.places_unnamed, rules.step_budget) == (True, True, budget)
    assert rules.pictures == table_pictures(description)
    assert [(p.name, p.role) for p in rules.pictures] == [
        ("dragged_obj", MOVED), ("frame_0", "arrangement"), ("frame_1", "arrangement"), ("frame_2", "arrangement")]
    frames = {(o.position.x, o.position.y) for image in description.prompt_images if image.kind == "scene"
              for o in image.objects}
    assert rules.places == tuple(sorted(frames))
    assert PlanRules.for_episode(description, facts, budget, anchor="id", matching="first",
                                 reasoning="field", prefix_chars=300).prefix_chars == 300
    twist, budget = load_fixture("twist")  # demonstrations only: no pictures, no places
    rules = PlanRules.for_episode(twist, get_task("twist").facts, budget, anchor="id", matching="first",
                                  reasoning="field")
    assert rules.pictures == () and rules.places == ()
    both = replace(twist, prompt_images=(*twist.prompt_images, *description.prompt_images))
    assert table_pictures(both) == table_pictures(description)


def test_the_constraint_carries_the_reasoning_prefix_and_its_name() -> None:
    prefix = replace(RULES, reasoning="prefix", prefix_chars=321, delimiter="###")
    constraint = prefix.constraint()
    assert constraint.reasoning is not None
    assert (constraint.reasoning.delimiter, constraint.reasoning.max_chars) == ("###", 321)
    assert constraint.name == "action_plan" and constraint.staging is prefix
    assert RULES.constraint().reasoning is None and RULES.refine('{"reasoning": ["r"], "actions": [' + json.dumps(
        pnp(1, (100, 200), (300, 400))))


def test_the_prefix_mode_reads_after_the_first_delimiter_even_at_the_start() -> None:
    prefix = replace(RULES, reasoning="prefix")
    one = json.dumps(pnp(1, (1, 2), (3, 4)))
    assert prefix.written(prefix.delimiter + '{"actions": [' + one + "]}") == (None, (json.loads(one),))
    assert RULES.written('{"reasoning": [' + one + ", ") == (None, ())  # items of another open list are no actions
    twice = "r" + prefix.delimiter + '{"actions": [' + one + "]}" + prefix.delimiter + '{"actions": []}'
    assert prefix.written(twice) == (None, (json.loads(one),))


def test_an_anchored_plan_ends_at_a_place_the_table_allows() -> None:
    matching = replace(RULES, matching="first")
    table = {"dragged_obj": 1, "base_obj": 2}
    # object 3's centre is nearest, but the table sends the dragged object to its base or a shown place
    assert anchored_plan((pnp(1, (0, 0), (480, 590)),), matching, table) == (pnp(1, (100, 200), (300, 400)),)
    assert anchored_plan((pnp(1, (0, 0), (480, 590)),), matching, None) == (pnp(1, (100, 200), (500, 600)),)


def test_the_whole_plan_schema_of_an_episode() -> None:
    from nlap_local.policy.schema import PlanLimits, action_schema

    steps = RULES.schema(None, ())["properties"]["reasoning"]
    assert RULES.schema(None, ()) == {
        "type": "object", "properties": {"reasoning": steps, "actions": {
            "type": "array", "prefixItems": [RULES._action_item(None, ())],
            "items": action_schema(PlanLimits((1, 2, 3), 3)), "minItems": 1, "maxItems": 3}},
        "required": ["reasoning", "actions"], "additionalProperties": False}


def test_free_coordinates_offer_one_branch_per_primitive() -> None:
    ids = {"enum": [1, 2, 3]}
    assert replace(RULES, anchor="none")._action_item(None, ()) == {"anyOf": [
        pr._action("pick_and_place", ids, pr._free(), pr._free()), pr._action("sweep", ids, pr._free(), pr._free())]}


def test_point_first_orders_each_anchored_branch_and_an_undescribed_object_starts_anywhere() -> None:
    point = replace(RULES, anchor="point", scene_ids=(1, 2, 3, 4))
    branches = point._action_item(None, ())["anyOf"]
    assert [list(b["properties"]) for b in branches[:4]] == [
        ["action_type", "from", "target_object_id", "rotation", "to"]] * 4
    assert branches[3]["properties"]["target_object_id"] == {"enum": [4]}
    assert branches[3]["properties"]["from"] == pr._free()  # 4 has no described centre


def test_the_table_and_moves_unnamed_decide_the_targets_among_more_objects() -> None:
    four = replace(RULES, matching="first", scene_ids=(1, 2, 3, 4))
    assert four.allowed(TABLE, four.positions(()))[0] == [1, 3]  # 4 is neither named nor a base
    unnamed = replace(four, moves_unnamed=True)
    assert unnamed.allowed({"dragged_obj": 1, "base_obj": 2}, unnamed.positions(()))[0] == [1, 3, 4]


def test_the_next_action_follows_the_written_table() -> None:
    matching = replace(RULES, matching="first")
    item = matching.schema(TABLE, ())["properties"]["actions"]["prefixItems"][-1]
    assert item == matching._action_item(TABLE, ()) != matching._action_item(None, ())
