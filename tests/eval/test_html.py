"""report.html's files without a browser: the inlined index, the lazily loaded chunks, `nlap report --open`."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from nlap_local.eval.html import CHUNK_SIZE, episode_order, script_json, write_html
from nlap_local.eval.report import load_results, tables

FIXTURE = Path(__file__).resolve().parents[2] / "fixtures" / "eval" / "records.jsonl"


@pytest.fixture
def run_dir(tmp_path: Path) -> Path:
    shutil.copy(FIXTURE, tmp_path / "records.jsonl")
    return tmp_path


def inlined_index(page: str) -> dict[str, Any]:
    start = page.index("<script type=application/json id=episode-index>") + len(
        "<script type=application/json id=episode-index>")
    return json.loads(page[start:page.index("</script>", start)])


def chunk_details(path: Path) -> list[dict[str, Any]]:
    text = path.read_text(encoding="utf-8")
    head = text[:text.index(",")]
    assert head.startswith("nlapViewer.receive(") and text.endswith(");\n")
    return json.loads(text[text.index(",") + 1:-3])


def many_records(count: int) -> list[dict[str, Any]]:
    base = json.loads(FIXTURE.read_text(encoding="utf-8").splitlines()[0])
    return [{**base, "seed": seed} for seed in range(count)]


def test_the_page_inlines_a_summary_per_episode_and_the_chunks_hold_the_details(run_dir: Path) -> None:
    results, records = load_results(run_dir)
    page = write_html(run_dir, records, tables(results)).read_text(encoding="utf-8")
    index = inlined_index(page)
    order = episode_order(records)
    assert [(e["model"], e["task"], e["seed"]) for e in index["episodes"]] == [
        (r["model"], r["task"], r["seed"]) for r in order]
    assert "raw_output" not in json.dumps(index)  # the page stays small: text comes with the details
    chunks = sorted((run_dir / "report_files" / "episodes").glob("chunk-*.js"))
    assert len(chunks) == index["chunks"] == -(-len(records) // CHUNK_SIZE)
    details = [d for path in chunks for d in chunk_details(path)]
    assert [d["id"] for d in details] == list(range(len(records)))
    assert [d["raw_output"] for d in details] == [r.get("raw_output") for r in order]


def test_chunks_split_at_the_chunk_size_and_a_rerun_leaves_no_stale_chunk(tmp_path: Path) -> None:
    write_html(tmp_path, many_records(2 * CHUNK_SIZE + 1), [])
    folder = tmp_path / "report_files" / "episodes"
    sizes = [len(chunk_details(p)) for p in sorted(folder.glob("chunk-*.js"))]
    assert sizes == [CHUNK_SIZE, CHUNK_SIZE, 1]
    write_html(tmp_path, many_records(3), [])
    assert [p.name for p in sorted(folder.glob("chunk-*.js"))] == ["chunk-0000.js"]


def test_no_text_can_close_the_script_elements() -> None:
    hostile = {"raw": "</script><script>alert(1)</script><!-- \u2028"}
    text = script_json(hostile)
    assert "</" not in text and "<!--" not in text and json.loads(text) == hostile


def nlap(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "nlap_local", *args], capture_output=True, text=True,
                          env={**os.environ, **(env or {})}, timeout=300)


def test_report_open_hands_the_page_to_the_users_browser(run_dir: Path, tmp_path: Path) -> None:
    opened = tmp_path / "opened.txt"
    fake = tmp_path / "fake-browser"
    fake.write_text(f"#!{sys.executable}\nimport sys\nopen({str(opened)!r}, 'w').write(sys.argv[1])\n",
                    encoding="utf-8")
    fake.chmod(0o755)
    done = nlap("report", str(run_dir), "--no-plots", "--open", env={"BROWSER": str(fake)})
    assert done.returncode == 0, done.stderr
    assert opened.read_text(encoding="utf-8") == (run_dir / "report.html").resolve().as_uri()


def test_report_open_without_the_page_is_a_usage_error(run_dir: Path) -> None:
    done = nlap("report", str(run_dir), "--no-html", "--open")
    assert done.returncode == 2 and "--open needs the page" in done.stderr
    assert not (run_dir / "report.md").exists()


def test_importing_the_viewer_and_its_browser_driver_stays_light() -> None:
    code = ("import sys, json, nlap_local.eval.html, nlap_local.eval.browser, nlap_local.cli.bench_viewer; "
            "print(json.dumps([m for m in ('playwright', 'matplotlib', 'pybullet') if m in sys.modules]))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert json.loads(done.stdout) == []
