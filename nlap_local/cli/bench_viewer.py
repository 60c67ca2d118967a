"""`nlap bench viewer RUN...`: report.html's size and its time to first render in headless Chromium."""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import Any

import click

from nlap_local.cli.output import emit_json, emit_table, json_option
from nlap_local.core.errors import NlapError
from nlap_local.core.progress import note

TIMINGS = """() => {
  const nav = performance.getEntriesByType('navigation')[0];
  const paint = performance.getEntriesByName('first-contentful-paint')[0];
  return {fcp: paint ? paint.startTime : null, ready: window.nlapViewer.renderMs,
          dom: nav.domContentLoadedEventEnd, load: nav.loadEventEnd};
}"""


@click.command("viewer")
@click.argument("run_dirs", nargs=-1, required=True,
                type=click.Path(file_okay=False, exists=True, path_type=Path))
@click.option("--repeat", type=click.IntRange(1, 50), default=5, show_default=True,
              help="Page loads per run folder (each in a fresh browser context: nothing cached).")
@click.option("--screenshots", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Also save screenshots of the first RUN's page here (top, episode list, two episodes side by side).")
@json_option
def bench_viewer(run_dirs: tuple[Path, ...], repeat: int, screenshots: Path | None, as_json: bool) -> None:
    """Open each RUN's report.html from the file system in headless Chromium (Debian's, driven by Playwright;
    `nlap report RUN` writes the page) and print its size and medians over --repeat loads: first contentful
    paint, the viewer ready (episode list built), the load event (figures in), and opening the first episode
    (its details loaded lazily)."""
    from nlap_local.eval.browser import chromium

    for run_dir in run_dirs:
        if not (run_dir / "report.html").is_file():
            raise NlapError(f"{run_dir} has no report.html.", hint=f"Write it with `nlap report {run_dir}`.")
    rows = []
    with chromium() as browser:
        for run_dir in run_dirs:
            note(f"bench viewer: {run_dir} x {repeat}")
            rows.append(_measure(browser, run_dir, repeat))
        if screenshots is not None:
            shots = _screenshots(browser, run_dirs[0], screenshots)
            note(f"bench viewer: screenshots {', '.join(str(p) for p in shots)}")
    if as_json:
        emit_json({"repeat": repeat, "results": rows})
        return
    emit_table(f"nlap bench viewer: report.html from the file system, medians of {repeat} loads (ms)",
               ["run", "episodes", "report.html KB", "report_files MB", "chunks", "first paint", "viewer ready",
                "load event", "open an episode"],
               [[r["run"], r["episodes"], f"{r['html_bytes'] / 1024:.0f}", f"{r['details_bytes'] / 2**20:.1f}",
                 r["chunks"], _ms(r["fcp_ms"]), _ms(r["ready_ms"]), _ms(r["load_ms"]), _ms(r["open_ms"])]
                for r in rows])


def _measure(browser: Any, run_dir: Path, repeat: int) -> dict[str, Any]:
    page_path = (run_dir / "report.html").resolve()
    details = run_dir / "report_files"
    samples: dict[str, list[float]] = {"fcp": [], "ready": [], "load": [], "open": []}
    episodes = chunks = 0
    for _ in range(repeat):
        context = browser.new_context(viewport={"width": 1400, "height": 1000})
        try:
            page = context.new_page()
            page.goto(page_path.as_uri(), wait_until="load")
            page.wait_for_function("window.nlapViewer && window.nlapViewer.ready")
            page.wait_for_function("performance.getEntriesByName('first-contentful-paint').length > 0",
                                   timeout=10_000)
            found = page.evaluate(TIMINGS)
            for key in ("fcp", "ready", "load"):
                if found[key] is not None:
                    samples[key].append(float(found[key]))
            episodes = page.locator("#episode-list tbody tr").count()
            chunks = int(page.evaluate("JSON.parse(document.getElementById('episode-index').textContent).chunks"))
            if episodes:
                start = time.perf_counter()
                page.click("#episode-list tbody tr[data-id='0']")
                page.wait_for_selector(".pane[data-id='0']")
                samples["open"].append(1000 * (time.perf_counter() - start))
        finally:
            context.close()
    size = sum(p.stat().st_size for p in details.rglob("*") if p.is_file()) if details.is_dir() else 0
    return {"run": str(run_dir), "episodes": episodes, "html_bytes": page_path.stat().st_size,
            "details_bytes": size, "chunks": chunks,
            **{f"{k}_ms": round(statistics.median(v), 1) if v else None for k, v in samples.items()}}


def _screenshots(browser: Any, run_dir: Path, folder: Path) -> list[Path]:
    """The page's top, its episode list, and the first episode that has another run beside a second run of it."""
    folder.mkdir(parents=True, exist_ok=True)
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    try:
        page.goto((run_dir / "report.html").resolve().as_uri(), wait_until="load")
        page.wait_for_function("window.nlapViewer && window.nlapViewer.ready")
        shots = [folder / "viewer-top.png", folder / "viewer-episodes.png", folder / "viewer-side-by-side.png"]
        page.screenshot(path=str(shots[0]))
        page.locator("#episodes").scroll_into_view_if_needed()
        page.locator("#episodes").screenshot(path=str(shots[1]))
        pair = page.evaluate("""() => {
          const eps = JSON.parse(document.getElementById('episode-index').textContent).episodes;
          const models = eps.filter(e => e.completion_tokens);
          for (const a of models) for (const b of models)
            if (a.id < b.id && a.task === b.task && a.level === b.level && a.seed === b.seed && a.success !== b.success)
              return [a.id, b.id];
          return eps.length > 1 ? [eps[0].id, null] : null;
        }""")
        if pair is None:
            return shots[:2]
        first, second = pair
        hash_ = f"#episodes?open={first}" + (f"&with={second}" if second is not None else "")
        page.goto((run_dir / "report.html").resolve().as_uri() + hash_, wait_until="load")
        page.wait_for_selector(f".pane[data-id='{second if second is not None else first}']")
        page.locator("#episode-view").screenshot(path=str(shots[2]))
        return shots
    finally:
        page.close()


def _ms(value: float | None) -> str:
    return "-" if value is None else f"{value:.0f}"
