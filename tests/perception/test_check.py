"""check_describer passes the kit's describers and catches a describer that breaks each rule."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import pytest

from nlap_local.env.view import ARRANGEMENT
from nlap_local.eval.benches import get_bench
from nlap_local.perception import DESCRIBERS
from nlap_local.perception.check import CHECKS, check_describer
from nlap_local.perception.description import EpisodeDescription, ObjectDescription, Point
from nlap_local.perception.ground_truth import GroundTruth

TASKS = ["visual_manipulation", "rotate", "sweep_without_exceeding"]


@pytest.mark.parametrize("label", ["ground_truth", "noisy:p_shape=0.3,sigma=12,p_drop=0.1", "ground_truth:rotation=true"])
def test_the_kits_describers_pass(label: str) -> None:
    report = check_describer(label, get_bench("kit"), TASKS, (0, 1))
    assert report.ok, report.failures
    assert {r.check for r in report.results} == set(CHECKS) and len(report.results) == len(CHECKS) * 6


@dataclass(frozen=True)
class Flawed(GroundTruth):
    """Ground truth with one flaw, chosen by `flaw`."""

    flaw: str = ""

    @property
    def needs_privileged(self) -> bool:
        return self.flaw != "blind"  # says it reads pictures alone, and still wants labels

    def describe(self, view, seed, privileged=None):  # type: ignore[no-untyped-def]
        if self.flaw == "acts" and privileged is not None:
            view.step(privileged.oracle_run().actions[0].action)
        made = super().describe(view, seed, privileged)
        scene = made.environment
        first = scene.objects[0]
        if self.flaw == "moody":
            Flawed.calls = getattr(Flawed, "calls", 0) + 1  # type: ignore[attr-defined]
            first = dataclasses.replace(first, position=Point(100 + Flawed.calls, 5))  # type: ignore[attr-defined]
        elif self.flaw == "outside":
            first = dataclasses.replace(first, position=Point(4000, 5))
        elif self.flaw == "unknown_shape":
            first = dataclasses.replace(first, shape="teapot")
        pictures = made.prompt_images
        if self.flaw == "wrong_role":
            pictures = tuple(dataclasses.replace(image, role=ARRANGEMENT) for image in pictures)
        objects: tuple[ObjectDescription, ...] = (first, *scene.objects[1:])
        return EpisodeDescription(made.prompt, pictures, dataclasses.replace(scene, objects=objects),
                                  made.id_to_segm, made.id_to_key)


@pytest.mark.parametrize(("flaw", "check"), [
    ("blind", "privileged"), ("moody", "deterministic"), ("outside", "well_formed"),
    ("unknown_shape", "well_formed"), ("acts", "passive"), ("wrong_role", "pictures"),
])
def test_each_rule_catches_its_flaw(flaw: str, check: str) -> None:
    with DESCRIBERS.registered("flawed", "tests.perception.test_check:Flawed"):
        report = check_describer("flawed", get_bench("kit"), ["visual_manipulation"], (0,), {"flaw": flaw})
    assert report.describer == f"flawed:flaw={flaw}"
    assert {r.check for r in report.failures} == {check}, report.failures
