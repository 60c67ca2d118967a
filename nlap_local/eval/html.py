"""report.html: the tables, the plots and every episode's transcript (prompt, raw output, steps) and GIF."""

from __future__ import annotations

import json
from collections.abc import Sequence
from html import escape
from pathlib import Path
from typing import Any

from nlap_local.eval.table import Table

STYLE = """body{font-family:sans-serif;margin:2em;max-width:1400px}table{border-collapse:collapse;margin:1em 0}
td,th{border:1px solid #ccc;padding:3px 6px;font-size:13px}th{background:#f3f3f3}pre{white-space:pre-wrap;
background:#f8f8f8;padding:6px;font-size:12px;max-height:30em;overflow:auto}.ok{color:#1a7f37}.fail{color:#b42318}
details{margin:2px 0}summary{cursor:pointer;font-size:13px}img.plot{max-width:48%;margin:4px}"""


def table_html(table: Table) -> str:
    head = "".join(f"<th>{escape(h)}</th>" for h in table.header)
    rows = "".join("<tr>" + "".join(f"<td>{escape(c)}</td>" for c in row) + "</tr>" for row in table.rows)
    note = f"<p><small>{escape(table.note)}</small></p>" if table.note else ""
    return f"<h2>{escape(table.title)}</h2><table><tr>{head}</tr>{rows}</table>{note}"


def episode_html(run_dir: Path, record: dict[str, Any]) -> str:
    """One collapsible episode: verdict in the summary; transcript, raw output and GIF inside."""
    ok = bool(record.get("success"))
    verdict = "success" if ok else f"failed: {record.get('reason')}"
    summary = (f"{escape(str(record['task']))} {record['level']} seed {record['seed']} - "
               f"{escape(str(record['model']))} {escape(str(record['condition']))} - "
               f"<span class={'ok' if ok else 'fail'}>{escape(verdict)}</span>")
    parts = [f"<p>{escape(str(record.get('detail') or ''))}</p>"]
    transcript = record.get("transcript")
    path = run_dir / transcript if transcript else None
    if path is not None and path.is_file():
        document = json.loads(path.read_text(encoding="utf-8"))
        prompt = document.get("prompt", {})
        parts.append(f"<details><summary>system prompt</summary><pre>{escape(prompt.get('system', ''))}</pre>"
                     f"</details><details><summary>user prompt</summary><pre>{escape(prompt.get('user', ''))}"
                     "</pre></details>")
        steps = document.get("outcome", {}).get("steps", [])
        parts.append(f"<details><summary>executed steps ({len(steps)})</summary><pre>"
                     f"{escape(json.dumps(steps, indent=1))}</pre></details>")
        gif = path.with_suffix(".gif")
        if gif.is_file():
            parts.append(f"<img src='{escape(str(gif.relative_to(run_dir)))}' alt='top view per action'>")
    if record.get("raw_output"):
        parts.append(f"<p>raw output ({record.get('completion_tokens')} tokens, {record.get('finish_reason')}):"
                     f"</p><pre>{escape(str(record['raw_output']))}</pre>")
    return f"<details><summary>{summary}</summary>{''.join(parts)}</details>"


def write_html(run_dir: Path, records: Sequence[dict[str, Any]], tables: Sequence[Table]) -> Path:
    """Write run_dir/report.html (self-contained apart from the PNG and GIF files beside it)."""
    plots = sorted((run_dir / "plots").glob("*.png")) if (run_dir / "plots").is_dir() else []
    body = [f"<h1>NLaP evaluation: {escape(run_dir.name)}</h1>"] + [table_html(t) for t in tables]
    if plots:
        body.append("<h2>Success per task</h2>" + "".join(
            f"<img class=plot src='plots/{escape(p.name)}' alt='{escape(p.stem)}'>" for p in plots))
    order = sorted(records, key=lambda r: (str(r["model"]), str(r["condition"]), str(r["task"]), str(r["level"]),
                                           int(r["seed"])))
    body.append(f"<h2>Episodes ({len(order)})</h2>" + "".join(episode_html(run_dir, r) for r in order))
    path = run_dir / "report.html"
    path.write_text(f"<!doctype html><meta charset=utf-8><title>NLaP evaluation {escape(run_dir.name)}</title>"
                    f"<style>{STYLE}</style>{''.join(body)}", encoding="utf-8")
    return path
