"""Prompt-lookup drafts: the continuation of the history's last n-gram where it last occurred, longest n first;
and the width of a speculative step."""

from __future__ import annotations

from nlap_local.backends.lookup import NgramDrafter, speculation_width


def test_a_draft_continues_the_latest_earlier_occurrence_of_the_longest_ngram() -> None:
    drafter = NgramDrafter([7, 1, 2, 3, 4, 5, 9, 1, 2, 8, 6, 1, 2])
    # (9, 1, 2) and (8, 6, 1, 2) never occurred before; (1, 2) last did before 8
    assert drafter.draft(3) == [8, 6, 1]
    drafter.extend([8])
    assert drafter.draft(2) == [6, 1]  # (1, 2, 8) occurred once: what followed it
    drafter.extend([6, 1, 2, 3])  # (1, 2, 3) occurred after 7: its continuation 4 5 9
    assert drafter.draft(3) == [4, 5, 9]
    assert drafter.draft(99) == [4, 5, 9, 1, 2, 8, 6, 1, 2, 8, 6, 1, 2, 3]  # up to the history's end, not past
    assert drafter.draft(0) == []


def test_no_draft_without_a_repeated_ngram_and_a_single_token_is_no_match() -> None:
    assert NgramDrafter([1, 2, 3, 4]).draft(4) == []
    assert NgramDrafter([5, 1, 6, 1]).draft(4) == []  # 1 occurred before, but one token predicts little
    assert NgramDrafter().draft(2) == [] and NgramDrafter([3]).draft(2) == []
    repeat = NgramDrafter([4, 4, 4])
    assert repeat.draft(2) == [4]  # (4, 4) was followed by the last 4


def test_extending_token_by_token_drafts_as_building_at_once() -> None:
    history = [3, 1, 4, 1, 5, 9, 2, 6, 5, 3, 5, 8, 9, 7, 9, 3, 2, 3, 8, 4, 6, 2, 6, 4, 3, 3, 8, 3, 2, 7, 9, 5]
    grown = NgramDrafter()
    for i, token in enumerate(history):
        grown.extend([token])
        assert grown.draft(4) == NgramDrafter(history[: i + 1]).draft(4)


def test_a_step_is_as_wide_as_at_least_half_of_the_sequences_can_fill() -> None:
    assert speculation_width([1, 1, 5, 5], 5) == 5  # two of four fill five rows
    assert speculation_width([1, 1, 1, 5], 5) == 1  # one sequence's drafts would pad three with guesses
    assert speculation_width([3, 2, 4], 8) == 3
    assert speculation_width([9], 4) == 4  # never past the most a step may guess, plus its own token
    assert speculation_width([], 4) == 1 and speculation_width([0, 0], 4) == 1
