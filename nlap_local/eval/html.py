"""report.html: a viewer that opens from the file system: tables, figures, and every episode, its details loaded lazily."""

from __future__ import annotations

import json
import shutil
from collections.abc import Sequence
from html import escape
from importlib import resources
from pathlib import Path
from typing import Any

from nlap_local.eval.table import Table

DETAILS_DIR = "report_files"  # beside report.html; rewritten whole on every report
CHUNK_SIZE = 25  # episodes per lazily loaded script: a 900-episode run opens without reading its transcripts
SUMMARY_FIELDS = ("model", "condition", "describer", "task", "level", "seed", "success", "reason", "valid_plan",
                  "steps", "prompt_tokens", "completion_tokens")
DETAIL_FIELDS = ("model", "condition", "describer", "task", "level", "seed", "success", "reason", "detail",
                 "valid_plan", "plan", "plan_error", "raw_output", "finish_reason", "prompt_tokens",
                 "prompt_tokens_reused", "completion_tokens", "seconds", "modes", "constraint", "backend",
                 "example_task", "fingerprint", "model_sha256", "finished_at", "git_revision")
TRANSCRIPT_FIELDS = ("prompt", "description", "modes", "constraint")


def episode_order(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Records in the viewer's order: model, condition, describer, task, level, seed."""
    return sorted(records, key=lambda r: (str(r["model"]), str(r["condition"]), str(r.get("describer", "")),
                                          str(r["task"]), str(r["level"]), int(r["seed"])))


def episode_summary(index: int, record: dict[str, Any]) -> dict[str, Any]:
    """The row the episode list shows and filters on (inlined in report.html)."""
    row = {field: record.get(field) for field in SUMMARY_FIELDS}
    row["seconds"] = round(float((record.get("seconds") or {}).get("total", 0.0)), 2)
    return {"id": index, "chunk": index // CHUNK_SIZE, **row}


def episode_detail(run_dir: Path, index: int, record: dict[str, Any]) -> dict[str, Any]:
    """Everything the episode view shows: the record's fields and, when saved, its transcript and GIF."""
    detail: dict[str, Any] = {"id": index, **{field: record.get(field) for field in DETAIL_FIELDS}}
    transcript = record.get("transcript")
    path = run_dir / transcript if transcript else None
    if path is not None and path.is_file():
        document = json.loads(path.read_text(encoding="utf-8"))
        detail.update({field: document.get(field) for field in TRANSCRIPT_FIELDS if document.get(field) is not None})
        plan = document.get("plan") or {}
        detail["steps_detail"] = (document.get("outcome") or {}).get("steps", [])
        detail["reasoning"] = plan.get("reasoning")
        detail["vote"] = plan.get("vote")
        detail["sample_texts"] = plan.get("sample_texts")
        detail["program"] = plan.get("program")  # code as policies: how the sandbox's run ended
        detail["rounds"] = [{"message": r.get("message"), "raw_output": (r.get("plan") or {}).get("raw_text"),
                             "done": r.get("done"), "issues": (r.get("step") or {}).get("issues")}
                            for r in document.get("rounds") or []] or None  # the closed loop's rounds
        detail["transcript"] = str(transcript)
        gif = path.with_suffix(".gif")
        if gif.is_file():
            detail["gif"] = gif.relative_to(run_dir).as_posix()
    return detail


def script_json(value: Any) -> str:
    """JSON that is safe inside a <script> element (no "</script>", no "<!--")."""
    return json.dumps(value, ensure_ascii=False, separators=(",", ":")).replace("<", "\\u003c")


def table_html(table: Table) -> str:
    head = "".join(f"<th>{escape(h)}</th>" for h in table.header)
    rows = "".join("<tr>" + "".join(f"<td>{escape(c)}</td>" for c in row) + "</tr>" for row in table.rows)
    note = f"<p class=note>{escape(table.note)}</p>" if table.note else ""
    return (f"<section class=result-table><h2>{escape(table.title)}</h2><div class=scroll><table>"
            f"<thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table></div>{note}</section>")


def figures_html(run_dir: Path, figures: Sequence[Path]) -> str:
    if not figures:
        return ""
    items = []
    for png in figures:
        name = png.relative_to(run_dir).as_posix()
        pdf = png.with_suffix(".pdf")
        link = f" <a href='{escape(pdf.relative_to(run_dir).as_posix())}'>PDF</a>" if pdf.is_file() else ""
        items.append(f"<figure><img src='{escape(name)}' alt='{escape(png.stem)}'>"
                     f"<figcaption>{escape(png.stem)}{link}</figcaption></figure>")
    return f"<section id=figures><h2>Figures</h2><div class=figures>{''.join(items)}</div></section>"


def write_details(run_dir: Path, order: Sequence[dict[str, Any]]) -> int:
    """report_files/episodes/chunk-NNNN.js: CHUNK_SIZE episodes' details per script; returns the chunk count."""
    folder = run_dir / DETAILS_DIR
    if folder.is_dir():
        shutil.rmtree(folder)
    (folder / "episodes").mkdir(parents=True)
    chunks = (len(order) + CHUNK_SIZE - 1) // CHUNK_SIZE
    for chunk in range(chunks):
        first = chunk * CHUNK_SIZE
        details = [episode_detail(run_dir, first + i, r) for i, r in enumerate(order[first:first + CHUNK_SIZE])]
        # a script, not JSON: browsers refuse fetch() of file:// pages, but load <script src> from beside them
        (folder / "episodes" / f"chunk-{chunk:04d}.js").write_text(
            f"nlapViewer.receive({chunk},{script_json(details)});\n", encoding="utf-8")
    return chunks


def asset(name: str) -> str:
    return resources.files("nlap_local.eval").joinpath("viewer", name).read_text(encoding="utf-8")


def write_html(run_dir: Path, records: Sequence[dict[str, Any]], tables: Sequence[Table],
               figures: Sequence[Path] = ()) -> Path:
    """Write run_dir/report.html and its lazily loaded details under run_dir/report_files/."""
    order = episode_order(records)
    chunks = write_details(run_dir, order)
    index = {"run": run_dir.name, "chunk_size": CHUNK_SIZE, "chunks": chunks,
             "chunk_path": f"{DETAILS_DIR}/episodes/chunk-{{n}}.js",
             "episodes": [episode_summary(i, r) for i, r in enumerate(order)]}
    tables_html = "".join(table_html(t) for t in tables)
    page = f"""<!doctype html>
<html lang=en><head><meta charset=utf-8><meta name=viewport content="width=device-width, initial-scale=1">
<title>NLaP evaluation {escape(run_dir.name)}</title><style>{asset("viewer.css")}</style></head>
<body><header><h1>NLaP evaluation: {escape(run_dir.name)}</h1>
<nav><a href="#tables">Tables</a> <a href="#figures">Figures</a> <a href="#episodes">Episodes</a></nav></header>
<main><section id=tables>{tables_html}</section>{figures_html(run_dir, figures)}
<section id=episodes><h2>Episodes (<span id=episode-count>{len(order)}</span>)</h2>
<form id=filters aria-label="episode filters"></form>
<div class=scroll><table id=episode-list><thead></thead><tbody></tbody></table></div>
<div id=episode-view hidden></div></section></main>
<script type=application/json id=episode-index>{script_json(index)}</script>
<script>{asset("viewer.js")}</script></body></html>
"""
    path = run_dir / "report.html"
    path.write_text(page, encoding="utf-8")
    return path
