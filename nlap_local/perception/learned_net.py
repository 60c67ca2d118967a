"""The learned describer's network (torch): a small CNN over object crops with shape, texture and rotation heads."""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import nn

from nlap_local.perception.crops import CHANNELS, CROP, SCALARS, Crops
from nlap_local.perception.segments import period_of

# Rotation is regressed as (cos, sin) of 360 / period times the angle, one pair per period a shape repeats
# with (segments.symmetry_of), so a block's 0 and 90 degrees are one target and a letter's are two; or, with
# `rotation_bins` B > 0, classified into B bins of period / B degrees per period, refined by the circular
# mean of the winning bin and its two neighbours.
PERIODS = (360, 180, 120, 90, 72, 60)
BACKGROUND = "(none)"  # the shape class of a segment that is no object: the plane, the table, the effector


class CropNet(nn.Module):
    """Three conv blocks (32 -> 4 pixels); the crop sizes and each view's colour inside its mask (mean and
    spread, what separates "red" from "dark red") joined in; one linear head per question."""

    def __init__(self, shapes: int, textures: int, width: int = 16, rotation_bins: int = 0) -> None:
        super().__init__()
        self.rotation_bins = rotation_bins
        layers: list[nn.Module] = []
        channels = CHANNELS
        for out in (width, 2 * width, 4 * width):
            layers += [nn.Conv2d(channels, out, 3, padding=1), nn.BatchNorm2d(out), nn.ReLU(), nn.MaxPool2d(2)]
            channels = out
        self.features = nn.Sequential(*layers)
        flat = channels * (CROP // 8) ** 2
        self.trunk = nn.Sequential(nn.Linear(flat + SCALARS + COLOUR_STATS, 192), nn.ReLU())
        self.shape = nn.Linear(192, shapes)
        self.texture = nn.Linear(192, textures)
        self.rotation = nn.Linear(192, (rotation_bins or 2) * len(PERIODS))

    def forward(self, pixels: torch.Tensor, sizes: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        x = self.features(pixels).flatten(1)
        h = self.trunk(torch.cat([x, sizes, colour_stats(pixels)], dim=1))
        return self.shape(h), self.texture(h), self.rotation(h)


COLOUR_STATS = 12  # per view: mean and standard deviation of R, G, B over the mask


def colour_stats(pixels: torch.Tensor) -> torch.Tensor:
    """(N, COLOUR_STATS) from crops laid out as front RGB + mask, top RGB + mask."""
    out = []
    for k in (0, 4):
        rgb, mask = pixels[:, k:k + 3], pixels[:, k + 3:k + 4]
        count = mask.sum((2, 3)).clamp_min(1.0)
        mean = (rgb * mask).sum((2, 3)) / count
        spread = (((rgb - mean[:, :, None, None]) ** 2 * mask).sum((2, 3)) / count).sqrt()
        out += [mean, spread]
    return torch.cat(out, dim=1)


def as_tensors(crops: Crops) -> tuple[torch.Tensor, torch.Tensor]:
    """Crops as the network reads them: pixels scaled to [0, 1]."""
    return torch.from_numpy(crops.pixels).float().div_(255.0), torch.from_numpy(crops.sizes)


def sha256_of(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def save(model: CropNet, shapes: list[str], textures: list[str], path: Path) -> str:
    """Write the weights (float16 safetensors, vocabularies in the metadata); returns their sha256.

    The header is rewritten with sorted keys: safetensors keeps the metadata in a hash map and writes it in
    a different order in each process, so the same tensors gave files with different sha256s."""
    from safetensors.torch import save as to_bytes

    state = {k: v.detach().to(torch.float16 if v.is_floating_point() else v.dtype).contiguous()
             for k, v in model.state_dict().items()}
    meta = {"shapes": json.dumps(shapes), "textures": json.dumps(textures), "crop": str(CROP),
            "width": str(model.features[0].out_channels), "rotation_bins": str(model.rotation_bins)}
    path.write_bytes(canonical_safetensors(to_bytes(state, metadata=meta)))
    return sha256_of(path)


def canonical_safetensors(data: bytes) -> bytes:
    """The same file with its JSON header in sorted-key, compact form, padded with spaces to 8 bytes."""
    size = int.from_bytes(data[:8], "little")
    header = json.dumps(json.loads(data[8:8 + size]), sort_keys=True, separators=(",", ":")).encode()
    header += b" " * (-len(header) % 8)
    return len(header).to_bytes(8, "little") + header + data[8 + size:]


def load(path: Path) -> tuple[CropNet, list[str], list[str]]:
    """The network in eval mode and its shape and texture vocabularies, as `save` wrote them."""
    from safetensors import safe_open

    with safe_open(str(path), framework="pt") as handle:
        meta = handle.metadata()
        state = {k: handle.get_tensor(k) for k in handle.keys()}  # noqa: SIM118 (safe_open is no mapping)
    shapes, textures = json.loads(meta["shapes"]), json.loads(meta["textures"])
    model = CropNet(len(shapes), len(textures), int(meta["width"]), int(meta.get("rotation_bins", "0")))
    model.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in state.items()})
    return model.eval(), shapes, textures


def rotation_targets(degrees: torch.Tensor, periods: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(N, 2 * len(PERIODS)) regression targets and the mask of the pair each object's period uses."""
    targets = torch.zeros(len(degrees), 2 * len(PERIODS))
    used = torch.zeros_like(targets, dtype=torch.bool)
    for k, period in enumerate(PERIODS):
        rows = periods == period
        angle = degrees[rows] * (2 * math.pi / period)
        targets[rows, 2 * k], targets[rows, 2 * k + 1] = torch.cos(angle), torch.sin(angle)
        used[rows, 2 * k:2 * k + 2] = True
    return targets, used


def rotation_bin_targets(degrees: torch.Tensor, periods: torch.Tensor, bins: int
                         ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per object the index of its period in PERIODS, its bin (bin b is centred on b * period / bins) and
    whether it has a period at all."""
    index = torch.zeros(len(degrees), dtype=torch.long)
    target = torch.zeros(len(degrees), dtype=torch.long)
    used = torch.zeros(len(degrees), dtype=torch.bool)
    for k, period in enumerate(PERIODS):
        rows = periods == period
        index[rows] = k
        target[rows] = torch.round(degrees[rows] * bins / period).long() % bins
        used |= rows
    return index, target, used


@dataclass(frozen=True)
class Reading:
    """What the network reads off one crop: its shape (BACKGROUND: no object), texture and rotation."""

    shape: str
    texture: str
    rotation: int


def read(model: CropNet, shapes: list[str], textures: list[str], crops: Crops) -> list[Reading]:
    """The network's reading of every crop (batch inference, no gradients)."""
    if not len(crops):
        return []
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # a picture's few crops: waking a thread pool on busy cores cost 8x (measured)
    try:
        with torch.inference_mode():
            shape_logits, texture_logits, turns = model(*as_tensors(crops))
    finally:
        torch.set_num_threads(threads)
    out = []
    for s, t, turn in zip(shape_logits.argmax(1).tolist(), texture_logits.argmax(1).tolist(), turns.tolist(),
                          strict=True):
        out.append(Reading(shapes[s], textures[t], decode_rotation(shapes[s], turn, model.rotation_bins)))
    return out


def decode_rotation(shape: str, turn: list[float], bins: int = 0) -> int:
    """Integer degrees in [0, period) from the head's output for the shape's period, rounded as ground truth."""
    if shape == BACKGROUND or (period := period_of(shape)) == 0:
        return 0
    k = PERIODS.index(period)
    if bins:
        logits = turn[k * bins:(k + 1) * bins]
        best = max(range(bins), key=logits.__getitem__)
        window = [(best + d) % bins for d in (-1, 0, 1)]
        top = max(logits[b] for b in window)
        weights = [math.exp(logits[b] - top) for b in window]
        angles = [2 * math.pi * b / bins for b in window]
        turn_angle = math.atan2(sum(w * math.sin(a) for w, a in zip(weights, angles, strict=True)),
                                sum(w * math.cos(a) for w, a in zip(weights, angles, strict=True)))
        value = math.degrees(turn_angle) % 360 * period / 360
    else:
        value = math.degrees(math.atan2(turn[2 * k + 1], turn[2 * k])) % 360 * period / 360
    out = math.floor(value + 0.5)
    return 0 if out >= period else out
