"""report.html in a real headless Chromium, opened from the file system: tables, filters, episodes, no errors."""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from nlap_local.backends.scripted import ScriptedBackend
from nlap_local.eval.browser import chromium, missing_reason
from nlap_local.eval.html import CHUNK_SIZE
from nlap_local.eval.report import write_report
from nlap_local.eval.run import run_sweep, store_for
from nlap_local.eval.sweep import SweepConfig, validate

pytestmark = pytest.mark.slow
REQUIRED = "NLAP_REQUIRE_BROWSER"  # .ci/run sets it: there a missing browser fails instead of skipping
MODEL = "smollm2-135m-instruct-q4_1"  # a catalog id; the sweep's factory answers for it with a script
HOSTILE = "<script>window.pwned = 1</script><img src=x onerror=\"window.pwned = 1\"> & </pre>"


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    reason = missing_reason()
    if reason is not None:
        if os.environ.get(REQUIRED):
            pytest.fail(f"{REQUIRED} is set but no browser can run: {reason}")
        pytest.skip(f"no browser for the report viewer's tests: {reason}")
    with chromium() as launched:
        yield launched


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real sweep (simulator, baselines, a scripted model under two conditions), transcripts and GIFs, reported."""
    folder = tmp_path_factory.mktemp("viewer-run")
    config = validate(SweepConfig(tasks=("rotate", "visual_manipulation"), episodes=2, first_seed=20,
                                  models=("oracle", "perfect-text", "random", MODEL), conditions=("cot", "no_cot"),
                                  workers=1, transcripts=True, gifs=True))
    run_sweep(config, folder, progress=False,
              factory=lambda model: ScriptedBackend(lambda request: "Which object? I cannot tell.", model_id=model))
    # one episode's model text tries to be markup: the viewer must show it as text
    lines = store_for(folder).path.read_text(encoding="utf-8").splitlines()
    records = [json.loads(line) for line in lines]
    target = next(r for r in records if r["model"] == "perfect-text" and r["task"] == "rotate")
    target["raw_output"] = HOSTILE + target["raw_output"]
    store_for(folder).path.write_text("".join(json.dumps(r) + "\n" for r in records), encoding="utf-8")
    write_report(folder)
    return folder


def records_of(run_dir: Path) -> list[dict[str, Any]]:
    return list(store_for(run_dir).load(repair=False).records)


class Page:
    """A page of report.html with every console error and uncaught exception collected."""

    def __init__(self, browser: Any, url: str) -> None:
        self.page = browser.new_page(viewport={"width": 1400, "height": 1000})
        self.errors: list[str] = []
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(f"uncaught: {e}"))
        self.page.goto(url)
        self.page.wait_for_function("window.nlapViewer && window.nlapViewer.ready")

    def rows(self) -> list[list[str]]:
        return self.page.eval_on_selector_all(
            "#episode-list tbody tr", "rows => rows.map(r => Array.from(r.cells, c => c.textContent))")

    def open(self, episode_id: int) -> None:
        self.page.click(f"#episode-list tbody tr[data-id='{episode_id}']")
        self.page.wait_for_selector(f".pane[data-id='{episode_id}']")

    def close(self) -> None:
        self.page.close()


@pytest.fixture
def page(browser: Any, run_dir: Path) -> Iterator[Page]:
    opened = Page(browser, (run_dir / "report.html").as_uri())
    yield opened
    errors = opened.errors
    opened.close()
    assert errors == [], f"the page logged errors: {errors}"


def viewer_ids(run_dir: Path) -> dict[tuple[str, str, str, int], int]:
    """(model, condition, task, seed) -> the viewer's episode id, from the index report.html inlines."""
    html = (run_dir / "report.html").read_text(encoding="utf-8")
    start = html.index("<script type=application/json id=episode-index>") + len(
        "<script type=application/json id=episode-index>")
    index = json.loads(html[start:html.index("</script>", start)])
    return {(e["model"], e["condition"], e["task"], e["seed"]): e["id"] for e in index["episodes"]}


def test_the_tables_and_figures_render(page: Page, run_dir: Path) -> None:
    made = write_report(run_dir)  # the same tables as the fixture's report
    shown = page.page.eval_on_selector_all(
        "#tables section.result-table", "sections => sections.map(s => [s.querySelector('h2').textContent, "
        "s.querySelectorAll('tbody tr').length])")
    assert shown == [[t.title, len(t.rows)] for t in made["tables"]]
    placement = page.page.inner_text("#tables section.result-table:first-child tbody")
    assert "rotate" in placement and "visual_manipulation" in placement
    images = page.page.eval_on_selector_all("#figures img", "imgs => imgs.map(i => [i.complete, i.naturalWidth])")
    assert len(images) == len(made["plots"]) and images and all(done and width > 100 for done, width in images)


def test_every_episode_is_listed_and_a_filter_changes_the_rows(page: Page, run_dir: Path) -> None:
    records = records_of(run_dir)
    assert len(page.rows()) == len(records) == 2 * 2 * (3 + 2)  # tasks x seeds x (baselines + conditions)
    page.page.select_option("select[name=model]", "oracle")
    rows = page.rows()
    assert len(rows) == sum(r["model"] == "oracle" for r in records) == 4
    assert {row[4] for row in rows} == {"oracle"}
    assert page.page.inner_text("#episode-count") == f"4 of {len(records)}"
    page.page.select_option("select[name=task]", "rotate")
    assert [row[1] for row in page.rows()] == ["rotate", "rotate"]
    page.page.select_option("select[name=model]", "")
    page.page.select_option("select[name=task]", "")
    page.page.select_option("select[name=outcome]", "failed")
    failed = sum(not r["success"] for r in records)
    assert len(page.rows()) == failed and failed > 0  # random fails
    assert all(row[7].startswith("failed: ") for row in page.rows())
    page.page.select_option("select[name=outcome]", "failed: no_valid_plan")
    assert {(row[4], row[5]) for row in page.rows()} == {(MODEL, "cot"), (MODEL, "no_cot")}  # the script's answer
    page.page.click("#filters button")
    assert len(page.rows()) == len(records)


def test_details_load_only_when_an_episode_opens(page: Page, run_dir: Path) -> None:
    assert page.page.evaluate("window.nlapViewer.chunksLoaded()") == []
    loaded = page.page.evaluate("performance.getEntriesByType('resource').map(e => e.name)")
    assert not [name for name in loaded if "chunk-" in name]
    episode = viewer_ids(run_dir)[("perfect-text", "-", "visual_manipulation", 21)]
    page.open(episode)
    assert page.page.evaluate("window.nlapViewer.chunksLoaded()") == [episode // CHUNK_SIZE]


def test_an_episode_opens_with_its_transcript_steps_and_gif(page: Page, run_dir: Path) -> None:
    record = next(r for r in records_of(run_dir)
                  if (r["model"], r["condition"], r["task"], r["seed"]) == ("perfect-text", "-", "visual_manipulation", 21))
    transcript = json.loads((run_dir / record["transcript"]).read_text(encoding="utf-8"))
    episode = viewer_ids(run_dir)[("perfect-text", "-", "visual_manipulation", 21)]
    page.open(episode)
    pane = page.page.locator(f".pane[data-id='{episode}']")
    assert page.page.inner_text("#episode-view h3") == "visual_manipulation L1 seed 21"
    assert pane.locator(".raw-output").inner_text() == record["raw_output"]
    pane.locator("details.user-prompt summary").click()
    assert pane.locator("details.user-prompt pre").inner_text() == transcript["prompt"]["user"]
    assert pane.locator("table.steps tbody tr").count() == len(transcript["outcome"]["steps"]) >= 1
    assert pane.locator("table.plan tbody tr").count() == len(record["plan"]["actions"])
    gif = pane.locator("img.gif")
    assert gif.get_attribute("src") == Path(record["transcript"]).with_suffix(".gif").as_posix()
    page.page.wait_for_function(f"document.querySelector(\".pane[data-id='{episode}'] img.gif\").naturalWidth > 0")
    assert "#episodes?" in page.page.evaluate("location.hash") and f"open={episode}" in page.page.evaluate("location.hash")


def test_two_runs_of_the_same_episode_side_by_side_and_by_link(page: Page, browser: Any, run_dir: Path) -> None:
    ids = viewer_ids(run_dir)
    first, second = ids[("perfect-text", "-", "rotate", 20)], ids[(MODEL, "no_cot", "rotate", 20)]
    page.open(first)
    choices = page.page.locator("select[name=with] option").all_inner_texts()
    assert len(choices) == 1 + 4  # none, and the other four runs of rotate L1 seed 20
    page.page.select_option("select[name=with]", str(second))
    page.page.wait_for_selector(f".pane[data-id='{second}']")
    assert page.page.locator(".panes .pane").count() == 2
    link = page.page.url
    again = Page(browser, link)  # the address alone brings the same view back
    try:
        again.page.wait_for_selector(f".pane[data-id='{second}']")
        assert again.page.locator(".panes .pane").count() == 2 and again.errors == []
    finally:
        again.close()


def test_model_text_is_shown_as_text_never_as_markup(page: Page, run_dir: Path) -> None:
    episode = viewer_ids(run_dir)[next((r["model"], r["condition"], r["task"], r["seed"]) for r in records_of(run_dir)
                                       if HOSTILE in str(r.get("raw_output")))]
    page.open(episode)
    assert page.page.locator(f".pane[data-id='{episode}'] .raw-output").inner_text().startswith(HOSTILE)
    assert page.page.evaluate("window.pwned") is None


def test_a_missing_details_folder_says_how_to_mend_it(browser: Any, run_dir: Path, tmp_path: Path) -> None:
    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy)
    shutil.rmtree(copy / "report_files")
    opened = Page(browser, (copy / "report.html").as_uri())
    try:
        opened.page.click("#episode-list tbody tr[data-id='0']")
        message = opened.page.wait_for_selector("#episode-view .error").inner_text()
        assert "chunk-0000.js is missing" in message and "nlap report" in message
        assert [e for e in opened.errors if "ERR_FILE_NOT_FOUND" not in e] == []  # only the missing file itself
    finally:
        opened.close()


def test_bench_viewer_measures_the_page_it_opens(browser: Any, run_dir: Path, tmp_path: Path) -> None:
    import subprocess
    import sys

    shots = tmp_path / "shots"
    done = subprocess.run([sys.executable, "-m", "nlap_local", "bench", "viewer", str(run_dir), "--repeat", "1",
                           "--screenshots", str(shots), "--json"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    (row,) = json.loads(done.stdout)["results"]
    assert row["episodes"] == len(records_of(run_dir)) and row["chunks"] == 1
    assert row["html_bytes"] == (run_dir / "report.html").stat().st_size
    assert row["details_bytes"] == sum(p.stat().st_size for p in (run_dir / "report_files").rglob("*.js"))
    assert all(row[k] > 0 for k in ("fcp_ms", "ready_ms", "load_ms", "open_ms"))
    assert sorted(p.name for p in shots.iterdir()) == ["viewer-episodes.png", "viewer-side-by-side.png",
                                                       "viewer-top.png"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in shots.iterdir())
