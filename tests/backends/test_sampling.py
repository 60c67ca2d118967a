"""TokenPicker: greedy is argmax, masks are respected (as bool arrays and as llguidance bitmasks), seeded draws
repeat, top-k/top-p narrow the draw."""

from __future__ import annotations

import numpy as np
import pytest

from nlap_local.backends.guidance import AllowedTokens
from nlap_local.backends.protocol import Sampling
from nlap_local.backends.sampling import TokenPicker


def logits(seed: int = 0, n: int = 1000) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=n).astype(np.float32)


def test_greedy_is_the_argmax_and_the_masked_argmax() -> None:
    row = logits()
    assert TokenPicker(Sampling()).pick(row.copy(), None) == int(row.argmax())
    allowed = np.zeros(row.shape[0], dtype=bool)
    allowed[[5, 17, 400]] = True
    assert TokenPicker(Sampling()).pick(row.copy(), allowed) == int([5, 17, 400][int(row[[5, 17, 400]].argmax())])


def test_a_mask_wider_than_the_logits_is_cut_to_them() -> None:
    row = logits(n=10)
    allowed = np.zeros(16, dtype=bool)  # masks come in 32-bit words; logits may be narrower
    allowed[3] = True
    assert TokenPicker(Sampling()).pick(row.copy(), allowed) == 3


@pytest.mark.parametrize("sampling", [Sampling(temperature=1.0, seed=7), Sampling(temperature=0.7, top_k=50, seed=7),
                                      Sampling(temperature=1.3, top_p=0.9, seed=7)])
def test_seeded_draws_repeat_and_stay_inside_the_mask(sampling: Sampling) -> None:
    allowed = np.zeros(1000, dtype=bool)
    allowed[::3] = True
    draws = []
    for _ in range(2):
        picker = TokenPicker(sampling)
        draws.append([picker.pick(logits(i), allowed) for i in range(200)])
    assert draws[0] == draws[1]
    assert all(t % 3 == 0 for t in draws[0])
    assert len(set(draws[0])) > 10  # it does sample


def test_top_k_one_and_a_tiny_top_p_are_greedy() -> None:
    for i in range(50):
        row = logits(i)
        assert TokenPicker(Sampling(temperature=1.0, top_k=1, seed=i)).pick(row.copy(), None) == int(row.argmax())
        assert TokenPicker(Sampling(temperature=1.0, top_p=1e-6, seed=i)).pick(row.copy(), None) == int(row.argmax())


def test_top_k_limits_the_draw_to_the_k_best() -> None:
    row = logits(3)
    best = set(np.argsort(-row)[:5].tolist())
    picker = TokenPicker(Sampling(temperature=5.0, top_k=5, seed=1))
    assert {picker.pick(row.copy(), None) for _ in range(300)} <= best


def bitmask(allowed: np.ndarray) -> AllowedTokens:
    """The llguidance form of a bool mask: bit t of little-endian 32-bit word t // 32."""
    words = np.packbits(np.concatenate([allowed, np.zeros(-len(allowed) % 32, dtype=bool)]), bitorder="little")
    return AllowedTokens(words.view(np.uint32), len(allowed))


def test_a_bitmask_says_what_its_bool_array_says_for_every_token() -> None:
    rng = np.random.default_rng(5)
    allowed = rng.random(1000) < 0.3
    allowed[[31, 63, 999]] = True  # a word's top bit, and the last token
    mask = bitmask(allowed)
    assert np.array_equal(mask.array(), allowed)
    assert [mask.permits(t) for t in range(1000)] == allowed.tolist()
    assert not mask.permits(1000) and not mask.permits(1023) and not mask.permits(-1)  # past the vocabulary


@pytest.mark.parametrize("seed", range(20))
def test_greedy_under_a_bitmask_is_the_masked_argmax_whether_or_not_the_best_token_is_allowed(seed: int) -> None:
    rng = np.random.default_rng(seed)
    row = logits(seed)
    row[rng.integers(0, 1000, size=3)] = row.max()  # ties: the first best token counts
    allowed = rng.random(1000) < 0.5
    allowed[int(row.argmax())] = bool(seed % 2)  # half the cases: the overall best is refused
    masked = np.where(allowed, row, -np.inf)
    assert TokenPicker(Sampling()).pick(row.copy(), bitmask(allowed)) == int(masked.argmax())
    assert TokenPicker(Sampling()).pick(row.copy(), allowed) == int(masked.argmax())


def test_seeded_draws_under_a_bitmask_are_those_under_its_bool_array() -> None:
    allowed = np.zeros(1000, dtype=bool)
    allowed[::7] = True
    for sampling in (Sampling(temperature=1.0, seed=3), Sampling(temperature=0.8, top_p=0.9, seed=3)):
        a, b = TokenPicker(sampling), TokenPicker(sampling)
        assert [a.pick(logits(i), bitmask(allowed)) for i in range(50)] == [b.pick(logits(i), allowed)
                                                                           for i in range(50)]
