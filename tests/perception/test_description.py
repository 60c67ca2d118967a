"""Description data renders to stable text in the format the planner's prompt shows."""

from __future__ import annotations

from nlap_local.perception.description import (
    EpisodeDescription,
    Extent,
    ImageDescription,
    ObjectDescription,
    Point,
)


def sample() -> EpisodeDescription:
    prompt_objects = (
        ImageDescription("dragged_obj_1", "object", (ObjectDescription(1, "flower", "red swirl"),)),
        ImageDescription("base_obj", "object", (ObjectDescription(2, "bowl", "blue"),)),
    )
    scene = ImageDescription("environment", "scene", (
        ObjectDescription(4, "bowl", "blue", Point(1500, 600), Extent(200, 120)),
        ObjectDescription(3, "flower", "red swirl", Point(700, 420), Extent(96, 64), rotation=90),
    ))
    return EpisodeDescription("Put the {dragged_obj_1} into the {base_obj}.", prompt_objects, scene, {3: 7, 4: 5})


def test_text_layout_is_exact() -> None:
    assert sample().to_text() == (
        "PROMPT: Put the {dragged_obj_1} into the {base_obj}.\n"
        "PROMPT IMAGES:\n"
        "dragged_obj_1 (object image):\n"
        '{"id": 1, "shape": "flower", "texture": "red swirl"}\n'
        "base_obj (object image):\n"
        '{"id": 2, "shape": "bowl", "texture": "blue"}\n'
        "OBJECTS IN THE ENVIRONMENT:\n"
        '{"id": 4, "shape": "bowl", "texture": "blue", "center_position": {"x": 1500, "y": 600}, '
        '"size": {"width": 200, "height": 120}}\n'
        '{"id": 3, "shape": "flower", "texture": "red swirl", "center_position": {"x": 700, "y": 420}, '
        '"size": {"width": 96, "height": 64}, "rotation": 90}'
    )


def test_body_map_is_kept_off_the_text_and_out_of_equality() -> None:
    episode = sample()
    assert "7" not in episode.to_text().split("OBJECTS IN THE ENVIRONMENT:")[0]
    assert episode.scene_ids == (4, 3)
    other = EpisodeDescription(episode.prompt, episode.prompt_images, episode.environment, {})
    assert other == episode and other.to_text() == episode.to_text()


def test_empty_scene_says_so() -> None:
    empty = EpisodeDescription("Rearrange to this {scene}.", (ImageDescription("scene", "scene", ()),),
                               ImageDescription("environment", "scene", ()))
    assert empty.to_text().endswith("scene (scene image):\n(no objects visible)\nOBJECTS IN THE ENVIRONMENT:\n"
                                    "(no objects visible)")


def test_dict_form_holds_what_the_text_shows_and_objects_run_in_id_order() -> None:
    episode = sample()
    data = episode.to_dict()
    assert data["prompt"] == episode.prompt
    assert data["environment"] == [o.to_dict() for o in episode.environment.objects]
    assert [image["name"] for image in data["prompt_images"]] == ["dragged_obj_1", "base_obj"]  # type: ignore[union-attr]
    assert "id_to_segm" not in data
    assert [o.id for o in episode.objects] == [1, 2, 4, 3]
