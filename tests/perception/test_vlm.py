"""The vlm describer: a tiny random VLM built from configs, in process and behind a local OpenAI-style server."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("torch")
pytest.importorskip("transformers")
pytest.importorskip("llguidance")

from nlap_local.backends.errors import BackendError
from nlap_local.backends.factory import load_vision_backend
from nlap_local.backends.hf_vision import TransformersVisionBackend
from nlap_local.eval.benches import get_bench
from nlap_local.perception import describe, describer_folder, describer_spec
from nlap_local.perception.base import DescriberError
from nlap_local.perception.check import check_describer
from nlap_local.perception.vlm import NOT_AN_OBJECT, answer_schema, question
from nlap_local.sim.vocab import EXTRA_TEXTURES, SHAPES, TEXTURES

from .tiny_vlm import build_tiny_vlm
from .vision_server import VisionServer, vision_server

TASKS = ("visual_manipulation", "rotate", "sweep_without_exceeding")


@pytest.fixture(scope="module")
def tiny_vlm(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_tiny_vlm(tmp_path_factory.mktemp("vlm") / "tiny-vlm")


@pytest.fixture(scope="module")
def server(tiny_vlm: Path) -> Iterator[VisionServer]:
    with vision_server(TransformersVisionBackend(tiny_vlm, "tiny-vlm", "")) as running:
        yield running


def test_a_random_vlm_under_the_constraint_still_gives_valid_descriptions(tiny_vlm: Path) -> None:
    report = check_describer(f"vlm:model={tiny_vlm}", get_bench("kit"), TASKS, seeds=(0,))
    assert report.ok, report.failures
    assert {r.check for r in report.results} == {"privileged", "deterministic", "passive", "well_formed",
                                                 "pictures", "scene"}


def test_it_reads_pixels_only_with_rotations_where_the_task_needs_them(tiny_vlm: Path) -> None:
    with get_bench("kit").open("rotate", "L1", 0) as opened:
        description = describe(opened.view, f"vlm:model={tiny_vlm}", privileged=opened.privileged)
    assert description.id_to_key == {}
    scene = description.environment.objects
    assert scene and all(o.rotation is not None and 0 <= o.rotation < 360 for o in scene)
    assert all(o.shape in SHAPES and (o.texture in TEXTURES or o.texture in EXTRA_TEXTURES)
               for o in description.objects)
    assert set(description.id_to_segm) == set(description.scene_ids)


def test_over_http_it_gives_the_texts_it_gives_in_process(tiny_vlm: Path, server: VisionServer) -> None:
    server.bodies.clear()
    with get_bench("kit").open("rotate", "L1", 1) as opened:
        over_http = describe(opened.view, f"vlm:model=openai:{server.base_url}#tiny-vlm,parallel=3")
        in_process = describe(opened.view, f"vlm:model={tiny_vlm}")
    assert over_http.to_text() == in_process.to_text()
    # one request per object segment (the table and the floor are never sent), pictures as base64 PNG parts
    assert len(server.bodies) >= 1 + len(over_http.environment.objects)
    kinds = [[p["type"] for p in body["messages"][0]["content"]] for body in server.bodies]
    assert ["image_url", "text"] in kinds  # the prompt's object picture: its front view
    assert ["image_url", "image_url", "text"] in kinds  # a scene object whose rotation is read: front and top
    first = server.bodies[0]["messages"][0]["content"]
    assert first[0]["image_url"]["url"].startswith("data:image/png;base64,")
    assert first[-1]["text"] == question(False, False)
    schemas = [body["response_format"]["json_schema"]["schema"] for body in server.bodies]
    assert answer_schema(False) in schemas and answer_schema(True) in schemas


def test_the_answer_can_only_name_the_kits_vocabulary() -> None:
    schema = answer_schema(True)
    assert schema["properties"]["shape"]["enum"] == [*SHAPES, NOT_AN_OBJECT]
    assert set(schema["properties"]["texture"]["enum"]) == {*TEXTURES, *EXTRA_TEXTURES}
    assert schema["required"] == ["shape", "texture", "rotation"] and schema["additionalProperties"] is False
    assert "rotation" not in answer_schema(False)["properties"]
    assert "rotation" in question(True, True) and "rotation" not in question(False, False)
    assert "second" in question(True, True) and "second" not in question(False, True)


def test_a_missing_or_text_only_model_is_refused_with_the_fix(tiny_vlm: Path) -> None:
    with get_bench("kit").open("visual_manipulation", "L1", 0) as opened, \
            pytest.raises(DescriberError, match="needs a model") as caught:
        describe(opened.view, "vlm")
    assert "llama-server/NAME" in (caught.value.hint or "")
    with pytest.raises(BackendError, match="reads no pictures") as refused:
        load_vision_backend("smollm2-135m-instruct-q4_1")
    assert "--mmproj" in (refused.value.hint or "")
    with pytest.raises(DescriberError, match="side"):
        describer_spec("vlm:side=4")


def test_a_label_with_a_server_url_gets_a_folder_name_without_slashes(server: VisionServer) -> None:
    label = describer_spec(f"vlm:model=openai:{server.base_url}#tiny-vlm").label
    folder = describer_folder(label)
    assert "/" not in folder and folder.startswith("vlm-") and folder != describer_folder(label + "x")
    assert describer_folder("noisy:p_shape=0.2") == "noisy:p_shape=0.2"


def test_the_vision_backend_passes_the_backend_conformance_checks(tiny_vlm: Path) -> None:
    from nlap_local.backends.check import check_backend

    report = check_backend(TransformersVisionBackend(tiny_vlm, "tiny-vlm", ""))
    assert report.ok, str(report)
    assert report.result("images").status == "pass" and report.result("free_reasoning").status == "pass"
