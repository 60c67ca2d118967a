"""Training the learned describer: labelled crops from the kit's privileged side, a deterministic fit, its card."""

# Only this module (and the measurement that reuses its data) reads labels: the describer itself sees pixels.

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from nlap_local.env.view import FRONT_VIEW, TOP_VIEW
from nlap_local.perception.crops import Crops, crop_views, segments
from nlap_local.perception.segments import symmetry_of
from nlap_local.perception.space import rotation_degrees
from nlap_local.sim.vocab import EXTRA_TEXTURES, SHAPES, TEXTURES

if TYPE_CHECKING:
    from nlap_local.env.privileged import ObjectLabel
    from nlap_local.env.source import EpisodeSource
    from nlap_local.env.view import CameraImage

# The one place the data seeds are written: evaluations use seeds from 0, in-context examples from 100 000
# (eval/examples.py), tests and golden files 0-2; training, the held-out check and the error preset's fit use
# ranges none of them reach.
TRAIN_SEEDS = range(500_000, 500_064)
HELDOUT_SEEDS = range(600_000, 600_003)
PRESET_SEEDS = range(600_100, 600_110)  # the learned describer's confusions, for the noisy describer's preset
TRAINING_SEED = 0
EPOCHS = 12
ROTATION_BINS = 24  # 15-degree classes for a letter; the (cos, sin) regression read 52 % within 15 degrees, these 95 %
BATCH = 128
COMMAND = "nlap describers train"
SOURCES = ("object", "scene", "environment")  # a prompt object image, a prompt scene or frame, the workspace


@dataclass(frozen=True, eq=False)
class Samples:
    """Labelled crops: shape index (into `shapes`), texture index (-1: no object), rotation degrees and the
    period they fold by (0: none), which picture they come from (index into SOURCES), task and whether it rotates."""

    crops: Crops
    shape: np.ndarray
    texture: np.ndarray
    rotation: np.ndarray
    period: np.ndarray
    source: np.ndarray
    task: np.ndarray
    rotates: np.ndarray

    def __len__(self) -> int:
        return len(self.shape)


def vocabularies() -> tuple[list[str], list[str]]:
    """The class lists the network predicts: every shape and the background, every texture and gray."""
    from nlap_local.perception.learned_net import BACKGROUND

    return [*SHAPES, BACKGROUND], [*TEXTURES, *EXTRA_TEXTURES]


def episodes(bench: EpisodeSource, seeds: Iterable[int]) -> Iterator[tuple[str, str, int]]:
    """(task, level, seed) for every task, every level it exists at, every seed: L3's novel names included."""
    seeds = list(seeds)
    for task in bench.task_ids():
        for level in bench.levels(task):
            for seed in seeds:
                yield task, level, seed


def collect(bench: EpisodeSource, seeds: Iterable[int], progress: bool = False) -> Samples:
    """Every segment of every prompt picture and of the workspace's first view, cropped and labelled."""
    from nlap_local.perception.segments import period_of

    shapes, textures = vocabularies()
    parts: list[tuple[Crops, list[tuple[int, int, float, int, int]]]] = []
    tasks: list[str] = []
    rotating: list[bool] = []
    todo = list(episodes(bench, seeds))
    for n, (task, level, seed) in enumerate(todo):
        with bench.open(task, level, seed) as opened:
            view, privileged = opened.view, opened.privileged
            assert privileged is not None, "training needs a bench with labels"
            pictures: list[tuple[int, CameraImage, CameraImage | None, dict[int, ObjectLabel]]] = [
                (SOURCES.index(p.kind), p.views[FRONT_VIEW], p.views.get(TOP_VIEW), dict(privileged.picture_labels(p.name)))
                for p in view.prompt.pictures]
            now = view.observe((FRONT_VIEW, TOP_VIEW))
            pictures.append((2, now[FRONT_VIEW], now[TOP_VIEW], dict(privileged.scene_labels())))
            for source, front, top, labels in pictures:
                bodies = segments(front)
                rows = []
                for body in bodies:
                    label = labels.get(body)
                    if label is None:
                        rows.append((len(shapes) - 1, -1, 0.0, 0, source))
                        continue
                    period = period_of(label.shape)
                    degrees = rotation_degrees(label.yaw, symmetry_of(label.shape)) if period else 0
                    rows.append((shapes.index(label.shape), textures.index(label.texture), float(degrees), period,
                                 source))
                parts.append((crop_views(front, top, bodies), rows))
                tasks += [task] * len(bodies)
                rotating += [view.facts.rotates] * len(bodies)
        if progress and (n + 1) % 50 == 0:
            print(f"  {n + 1}/{len(todo)} episodes", flush=True)
    table = np.array([r for _, rows in parts for r in rows], dtype=np.float64).reshape(-1, 5)
    crops = Crops(np.concatenate([c.pixels for c, _ in parts]), np.concatenate([c.sizes for c, _ in parts]))
    return Samples(crops, table[:, 0].astype(np.int64), table[:, 1].astype(np.int64), table[:, 2].astype(np.float32),
                   table[:, 3].astype(np.int64), table[:, 4].astype(np.int64), np.array(tasks), np.array(rotating))


def fit(samples: Samples, epochs: int = EPOCHS, seed: int = TRAINING_SEED, progress: bool = False,
        rotation_bins: int = ROTATION_BINS) -> Any:
    """A CropNet fitted to `samples`, deterministically: fixed seed, fixed data order, deterministic kernels."""
    import torch

    from nlap_local.perception.learned_net import (
        PERIODS,
        CropNet,
        as_tensors,
        rotation_bin_targets,
        rotation_targets,
    )

    torch.manual_seed(seed)
    torch.use_deterministic_algorithms(True)
    torch.set_num_threads(2)
    shapes, textures = vocabularies()
    model = CropNet(len(shapes), len(textures), rotation_bins=rotation_bins)
    pixels, sizes = as_tensors(samples.crops)
    shape = torch.from_numpy(samples.shape)
    texture = torch.from_numpy(samples.texture)
    turn, used = rotation_targets(torch.from_numpy(samples.rotation), torch.from_numpy(samples.period))
    period_index, turn_bin, has_period = rotation_bin_targets(torch.from_numpy(samples.rotation),
                                                              torch.from_numpy(samples.period), rotation_bins or 1)
    steps = epochs * math.ceil(len(samples) / BATCH)
    optimiser = torch.optim.AdamW(model.parameters(), lr=3e-3, weight_decay=1e-4)
    schedule = torch.optim.lr_scheduler.OneCycleLR(optimiser, max_lr=3e-3, total_steps=steps)
    order = torch.Generator().manual_seed(seed)
    model.train()
    for epoch in range(epochs):
        total = 0.0
        for batch in torch.randperm(len(samples), generator=order).split(BATCH):
            shape_logits, texture_logits, turn_out = model(pixels[batch], sizes[batch])
            loss = torch.nn.functional.cross_entropy(shape_logits, shape[batch])
            objects = texture[batch] >= 0
            if objects.any():
                loss = loss + torch.nn.functional.cross_entropy(texture_logits[objects], texture[batch][objects])
            if rotation_bins:
                rows = has_period[batch]
                if rows.any():
                    per_period = turn_out[rows].view(-1, len(PERIODS), rotation_bins)
                    chosen = per_period[torch.arange(len(per_period)), period_index[batch][rows]]
                    loss = loss + torch.nn.functional.cross_entropy(chosen, turn_bin[batch][rows])
            else:
                mask = used[batch]
                if mask.any():
                    loss = loss + ((turn_out - turn[batch])[mask] ** 2).mean()
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            schedule.step()
            total += float(loss.detach()) * len(batch)
        if progress:
            print(f"  epoch {epoch + 1}/{epochs}: loss {total / len(samples):.4f}", flush=True)
    return model.eval()


@dataclass(frozen=True)
class Accuracy:
    """Held-out accuracy of one group of objects (counts, so groups can be pooled)."""

    objects: int
    shape: int
    texture: int
    rotated: int  # objects whose rotation is scored (tasks that rotate, scenes, shapes with a period)
    rotation: int  # of those, within ROTATION_TOLERANCE degrees

    def as_dict(self) -> dict[str, Any]:
        def share(k: int, n: int) -> float | None:
            return round(k / n, 4) if n else None

        return {"objects": self.objects, "shape": share(self.shape, self.objects),
                "texture": share(self.texture, self.objects), "rotated": self.rotated,
                "rotation_within_15": share(self.rotation, self.rotated)}


ROTATION_TOLERANCE = 15


def score(samples: Samples, model: Any) -> dict[str, Any]:
    """Shape, texture and rotation accuracy on labelled objects, for prompt pictures and the workspace apart,
    with how often a real object is read as no object and the reverse."""
    from nlap_local.perception.learned_net import read

    shapes, textures = vocabularies()
    readings = read(model, shapes, textures, samples.crops)
    predicted_shape = np.array([shapes.index(r.shape) for r in readings])
    predicted_texture = np.array([textures.index(r.texture) for r in readings])
    predicted_turn = np.array([r.rotation for r in readings], dtype=np.float64)
    objects = samples.texture >= 0
    period = np.maximum(samples.period, 1)
    gap = np.abs(predicted_turn - samples.rotation) % period
    near = np.minimum(gap, period - gap) <= ROTATION_TOLERANCE
    scored = objects & samples.rotates & (samples.source > 0) & (samples.period > 0)

    def group(rows: np.ndarray) -> Accuracy:
        o = rows & objects
        r = rows & scored
        return Accuracy(int(o.sum()), int((o & (predicted_shape == samples.shape)).sum()),
                        int((o & (predicted_texture == samples.texture)).sum()), int(r.sum()),
                        int((r & near & (predicted_shape == samples.shape)).sum()))

    everything = np.ones(len(samples), bool)
    background = ~objects
    return {"all": group(everything).as_dict(), "prompt": group(samples.source < 2).as_dict(),
            "scene": group(samples.source == 2).as_dict(),
            "missed_objects": int((objects & (predicted_shape == len(shapes) - 1)).sum()),
            "background_segments": int(background.sum()),
            "background_read_as_object": int((background & (predicted_shape != len(shapes) - 1)).sum())}


def train(bench: EpisodeSource, out: Path, *, epochs: int = EPOCHS, seeds: range = TRAIN_SEEDS,
          heldout: range = HELDOUT_SEEDS, seed: int = TRAINING_SEED, command: str = COMMAND,
          progress: bool = True, rotation_bins: int = ROTATION_BINS) -> dict[str, Any]:
    """Collect, fit, write the weights and their card beside them (out.with_suffix('.json')); returns the card."""
    import torch

    from nlap_local.perception.learned_net import save

    started = time.perf_counter()
    if progress:
        print(f"rendering the training episodes (seeds {seeds.start}-{seeds.stop - 1})", flush=True)
    samples = collect(bench, seeds, progress)
    rendered = time.perf_counter()
    if progress:
        print(f"{len(samples)} crops in {rendered - started:.0f} s; fitting", flush=True)
    model = fit(samples, epochs, seed, progress, rotation_bins)
    fitted = time.perf_counter()
    held = collect(bench, heldout)
    accuracy = score(held, model)
    shapes, textures = vocabularies()
    out.parent.mkdir(parents=True, exist_ok=True)
    digest = save(model, shapes, textures, out)
    card = {"weights": out.name, "sha256": digest, "command": command, "bench": bench.name,
            "train_seeds": [seeds.start, seeds.stop - 1], "heldout_seeds": [heldout.start, heldout.stop - 1],
            "training_seed": seed, "epochs": epochs, **({"rotation_bins": rotation_bins} if rotation_bins else {}),
            "train_crops": len(samples), "heldout_crops": len(held),
            "heldout_accuracy": accuracy, "torch": torch.__version__,
            "seconds": {"render": round(rendered - started, 1), "fit": round(fitted - rendered, 1)}}
    out.with_suffix(".json").write_text(json.dumps(card, indent=2) + "\n")
    return card


def empty_workspace(bench: EpisodeSource) -> dict[str, np.ndarray]:
    """Per camera, the kit's workspace with no object on the table, as the renderer draws it: the calibration
    picture a camera-fed system takes of its empty table. (A per-pixel median or most frequent colour over many
    renders does not give it: the tasks place objects in the same few regions, and bright faces saturate to
    white in most textures, so white wins there.)"""
    from nlap_local.eval.benches import KIT
    from nlap_local.sim.world import World

    if bench.name != KIT:
        raise NotImplementedError(f"the empty table of the {bench.name!r} bench is not rendered by the kit")
    with World() as world:
        return {camera: image.rgb.copy() for camera, image in world.render_views((FRONT_VIEW, TOP_VIEW)).items()}


def write_backgrounds(bench: EpisodeSource, folder: Path) -> list[Path]:
    """The pixels describer's empty-table pictures of `bench`, as PNG (background-<bench>-<camera>.png)."""
    from PIL import Image

    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for camera, picture in empty_workspace(bench).items():
        path = folder / f"background-{bench.name}-{camera}.png"
        Image.fromarray(picture).save(path, format="PNG", optimize=True)
        out.append(path)
    return out
