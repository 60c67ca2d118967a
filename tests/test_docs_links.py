"""The docs hold together: every relative link of README, CONTRIBUTING, ARCHITECTURE, BENCHMARKS and docs/*.md
names a file that exists and, with `#anchor`, a heading of that file (GitHub's slugs); the README stays short."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README_MAX_LINES = 250  # a newcomer reads it in five minutes (issue 37); measured results live in docs/results.md

FENCE = re.compile(r"^\s*(```|~~~)")
CODE_SPAN = re.compile(r"(`+)(.+?)\1")
# [text](target) and ![alt](target); the text may hold one level of brackets, the target no spaces but a title
LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")  # text may wrap
HEADING = re.compile(r"^ {0,3}(#{1,6})\s+(.*?)\s*#*\s*$")
HTML_ANCHOR = re.compile(r"<a\s+(?:name|id)=\"([^\"]+)\"", re.IGNORECASE)
EXTERNAL = re.compile(r"^[a-z][a-z0-9+.-]*:", re.IGNORECASE)  # http:, https:, mailto:, ...


def doc_files(root: Path = ROOT) -> list[Path]:
    named = [root / name for name in ("README.md", "CONTRIBUTING.md", "ARCHITECTURE.md", "BENCHMARKS.md")]
    return [p for p in named if p.exists()] + sorted((root / "docs").glob("*.md"))


def _prose(text: str) -> str:
    """`text` with fenced code blocks and inline code spans blanked out (same length, same line breaks)."""
    lines, fenced = [], False
    for line in text.split("\n"):
        fence = FENCE.match(line)
        lines.append(line if not (fenced or fence) else "")
        if fence:
            fenced = not fenced
    return CODE_SPAN.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), "\n".join(lines))


def slug(heading: str) -> str:
    """GitHub's anchor for a heading's text: links and emphasis rendered to their text, lower case, every
    character but letters, digits, spaces, '-' and '_' dropped, spaces to '-'."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link in a heading anchors on its text
    text = re.sub(r"<[^>]+>", "", text)  # inline HTML
    text = text.lower()
    text = "".join(ch for ch in text if ch.isalnum() or ch in " -_")
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Every anchor a file's headings (and explicit HTML anchors) give it, with GitHub's -1, -2 for repeats."""
    seen: dict[str, int] = {}
    found: set[str] = set()
    fenced = False
    for line in path.read_text(encoding="utf-8").splitlines():
        if FENCE.match(line):
            fenced = not fenced
            continue
        if fenced:
            continue
        found.update(HTML_ANCHOR.findall(line))
        match = HEADING.match(line)
        if not match:
            continue
        base = slug(match.group(2))
        count = seen.get(base, 0)
        seen[base] = count + 1
        found.add(base if count == 0 else f"{base}-{count}")
    return found


def broken_links(path: Path, root: Path = ROOT) -> list[str]:
    """'file:line: target (why)' for each relative link of `path` that leads nowhere."""
    problems = []
    prose = _prose(path.read_text(encoding="utf-8"))
    for match in LINK.finditer(prose):  # a link's text may wrap onto the next line
        target, number = match.group(1), prose.count("\n", 0, match.start()) + 1
        if EXTERNAL.match(target):
            continue
        file_part, _, anchor = target.partition("#")
        dest = (path.parent / file_part).resolve() if file_part else path
        where = f"{path.relative_to(root)}:{number}: {target}"
        if not dest.exists():
            shown = dest.relative_to(root) if dest.is_relative_to(root) else dest
            problems.append(f"{where} (no such file {shown})")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            problems.append(f"{where} (no heading gives #{anchor} in {dest.name})")
    return problems


@pytest.mark.parametrize("path", doc_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(path: Path) -> None:
    assert broken_links(path) == []


def test_every_doc_is_checked() -> None:
    names = {str(p.relative_to(ROOT)) for p in doc_files()}
    assert {"README.md", "CONTRIBUTING.md", "ARCHITECTURE.md", "BENCHMARKS.md", "docs/results.md",
            "docs/models.md"} <= names


def test_readme_stays_short() -> None:
    lines = (ROOT / "README.md").read_text(encoding="utf-8").count("\n")
    assert lines < README_MAX_LINES, f"README.md has {lines} lines; move detail into docs/ (limit {README_MAX_LINES})"


def test_readme_python_example_runs() -> None:
    """The README's Python example, as a newcomer pastes it (no model: perfect-text and a scripted backend)."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"^```python\n(.*?)^```$", text, flags=re.S | re.M)
    assert len(blocks) == 1, "the README has one Python example"
    done = subprocess.run([sys.executable, "-c", blocks[0]], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "OBJECTS IN THE ENVIRONMENT:" in done.stdout
    assert done.stdout.splitlines()[-2:] == [
        "True all goals achieved",
        "True [{'action_type': 'pick_and_place', 'target_object_id': 4, 'rotation': 0.0, 'from': {'x': 233.0, "
        "'y': 234.0}, 'to': {'x': 1041.0, 'y': 255.0}}]"]


def test_slugs_follow_github() -> None:
    assert slug("Our modes: anchored coordinates, a matching table, self-consistency") == \
        "our-modes-anchored-coordinates-a-matching-table-self-consistency"
    assert slug("Measured: `make reproduce-small`") == "measured-make-reproduce-small"
    assert slug("Sweeps on several machines: the Ray executor") == "sweeps-on-several-machines-the-ray-executor"
    assert slug("The closed loop (ours): `+closed`") == "the-closed-loop-ours-closed"
    assert slug("snake_case and A--B") == "snake_case-and-a--b"
    assert slug("See [the docs](docs/x.md) **now**") == "see-the-docs-now"


def test_the_checker_finds_broken_links(tmp_path: Path) -> None:
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "there.md").write_text("# There\n\n## A part: `code`\n\n## A part: `code`\n")
    page = tmp_path / "README.md"
    page.write_text(
        "# Page\n\n"
        "[ok](docs/there.md) [ok anchor](docs/there.md#a-part-code) [repeat](docs/there.md#a-part-code-1)\n"
        "[self](#page) ![picture](docs/there.md) [web](https://example.com/missing.md)\n"
        "[gone](docs/missing.md)\n"
        "[bad anchor](docs/there.md#no-such-part)\n"
        "[bad self](#nowhere)\n"
        "`[in code](docs/missing.md)`\n"
        "```\n[in a fence](docs/missing.md)\n```\n"
        "a [link whose text\nwraps](docs/gone.md)\n")
    found = broken_links(page, tmp_path)
    assert found == [
        "README.md:5: docs/missing.md (no such file docs/missing.md)",
        "README.md:6: docs/there.md#no-such-part (no heading gives #no-such-part in there.md)",
        "README.md:7: #nowhere (no heading gives #nowhere in README.md)",
        "README.md:12: docs/gone.md (no such file docs/gone.md)",
    ]
