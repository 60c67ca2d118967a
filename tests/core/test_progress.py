"""Progress bars and notes go to stderr only (stdout stays clean for --json), and nothing at all when disabled."""

from __future__ import annotations

import pytest

from nlap_local.core import progress
from nlap_local.core.progress import byte_progress, note


@pytest.fixture(autouse=True)
def plain_console(monkeypatch: pytest.MonkeyPatch) -> None:
    # rich would colour or narrow its output from these; the bar's text is what is checked
    for name in ("FORCE_COLOR", "TTY_COMPATIBLE", "TTY_INTERACTIVE"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("COLUMNS", "200")


def test_a_disabled_bar_writes_nothing_anywhere(capfd: pytest.CaptureFixture[str]) -> None:
    with byte_progress("verify tiny", 1000, enabled=False) as bar:
        bar.advance(400)
        bar.advance(600)
    assert capfd.readouterr() == ("", "")


def test_an_enabled_bar_shows_its_label_and_total_on_stderr(capsys: pytest.CaptureFixture[str]) -> None:
    with byte_progress("verify tiny", 2000) as bar:
        bar.advance(1500)
        bar.advance(500)
    out, err = capsys.readouterr()
    assert out == ""
    assert "verify tiny" in err and "2.0/2.0 kB" in err


def test_a_note_goes_to_stderr(capsys: pytest.CaptureFixture[str]) -> None:
    note("eval: resuming runs/x")
    assert capsys.readouterr() == ("", "eval: resuming runs/x\n")


def test_a_note_during_a_bar_is_printed_through_the_bar_and_stays_literal(capsys: pytest.CaptureFixture[str]) -> None:
    with byte_progress("pull tiny", 10) as bar:
        note("[bold]not markup[/bold] 12.5")
        bar.advance(10)
    out, err = capsys.readouterr()
    assert out == ""
    assert "[bold]not markup[/bold] 12.5\n" in err and "pull tiny" in err


def test_the_bar_lets_go_of_the_console_even_when_its_body_fails(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(RuntimeError, match="transfer broke"), byte_progress("pull tiny", 10):
        assert progress._active_console is not None
        raise RuntimeError("transfer broke")
    assert progress._active_console is None
    capsys.readouterr()
    note("after the bar")
    assert capsys.readouterr() == ("", "after the bar\n")
