"""Output conventions shared by every command: a rich table for people, one JSON document for machines."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Sequence
from typing import Any

import click


def json_option(func: Callable[..., Any]) -> Callable[..., Any]:
    """Adds `--json`: print exactly one JSON document on stdout instead of a table."""
    return click.option("--json", "as_json", is_flag=True, help="Print one JSON document on stdout (logs stay on stderr).")(func)


def emit_json(document: Any) -> None:
    """Write one JSON document to stdout."""
    json.dump(document, sys.stdout, indent=2, sort_keys=False, default=str)
    sys.stdout.write("\n")


def emit_table(title: str | None, columns: Sequence[str], rows: Sequence[Sequence[Any]],
               justify: dict[str, str] | None = None) -> None:
    """Print a table to stdout for people (GitHub markdown instead when NLAP_TABLE_FORMAT=markdown)."""
    import os

    if os.environ.get("NLAP_TABLE_FORMAT") == "markdown":
        sys.stdout.write(markdown_table(title, columns, rows) + "\n")
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title, show_lines=False, header_style="bold")
    for column in columns:
        table.add_column(column, justify=(justify or {}).get(column, "left"), no_wrap=True)  # type: ignore[arg-type]
    for row in rows:
        table.add_row(*("" if cell is None else str(cell) for cell in row))
    console = Console(file=sys.stdout)
    if not console.is_terminal:
        console = Console(file=sys.stdout, width=200)  # pipes and logs: never truncate cells
    console.print(table)


def markdown_table(title: str | None, columns: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A GitHub markdown table, its title as a bold line above it."""
    def cell(value: Any) -> str:
        return "" if value is None else str(value).replace("|", "\\|").replace("\n", " ")

    lines = [f"**{title}**", ""] if title else []
    lines += ["| " + " | ".join(cell(c) for c in columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def human_bytes(size: int) -> str:
    """1,234,567 -> '1.2 MB' (decimal units, as download sizes are quoted)."""
    value = float(size)
    for unit in ("B", "kB", "MB", "GB"):
        if value < 1000 or unit == "GB":
            return f"{value:.0f} {unit}" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1000
    return f"{value:.1f} GB"


def option_pairs(pairs: tuple[str, ...], flag: str) -> dict[str, object]:
    """KEY=VALUE flags as a dict (values stay strings: the describer converts them)."""
    out: dict[str, object] = {}
    for pair in pairs:
        key, eq, value = pair.partition("=")
        if not eq or not key.strip():
            raise click.BadParameter(f"expected KEY=VALUE, got {pair!r}", param_hint=flag)
        out[key.strip()] = value
    return out


def run_json(command: Sequence[str], what: str) -> Any:
    """The JSON document a benchmark process prints on stdout; a failure is one ClickException naming `what`."""
    import subprocess

    done = subprocess.run(list(command), capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise click.ClickException(f"{what} failed: {done.stderr.strip()[-600:]}")
    return json.loads(done.stdout)
