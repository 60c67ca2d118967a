"""A describer's confusion matrices as figures: true names down, read names across, shares of each row."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from nlap_local.eval.figures import DPI, PNG_METADATA, fixed_style, new_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def matrix(pairs: Sequence[Sequence[object]]) -> tuple[list[str], list[str], list[list[int]]]:
    """Rows (true names), columns (read names: the true ones first, in order, then any others) and counts."""
    counts: dict[tuple[str, str], int] = {}
    for true, read, n in pairs:
        key = (str(true), str(read))
        counts[key] = counts.get(key, 0) + int(str(n))
    rows = sorted({t for t, _ in counts})
    columns = rows + sorted({r for _, r in counts} - set(rows))
    return rows, columns, [[counts.get((t, r), 0) for r in columns] for t in rows]


def confusion_figure(pairs: Sequence[Sequence[object]], title: str, note: str) -> Figure:
    """One matrix: each cell the share of its row, darker for more; counts written where they are not zero."""
    rows, columns, counts = matrix(pairs)
    cell = 0.22 if len(columns) > 30 else 0.3
    figure = new_figure(2.2 + cell * len(columns), 1.6 + cell * len(rows))
    ax = figure.add_subplot()
    shares = [[n / max(1, sum(row)) for n in row] for row in counts]
    ax.imshow(shares, cmap="Blues", vmin=0, vmax=1, aspect="auto", interpolation="nearest")
    small = 5.5 if len(columns) > 30 else 6.5
    for i, row in enumerate(counts):
        for j, n in enumerate(row):
            if n:
                ax.text(j, i, str(n), ha="center", va="center", fontsize=small,
                        color="white" if shares[i][j] > 0.6 else "#222222")
    ax.set_xticks(range(len(columns)), columns, rotation=90, fontsize=small + 0.5)
    ax.set_yticks(range(len(rows)), rows, fontsize=small + 0.5)
    ax.set_xlabel("read as")
    ax.set_ylabel("ground truth")
    ax.spines[:].set_visible(False)
    ax.set_title(f"{title}\n{note}", fontsize=8)
    return figure


def write_confusions(result: dict[str, object], folder: Path, stem: str) -> list[Path]:
    """`stem`-shape.png and `stem`-texture.png from one `benchmarks.describers` result (prompt and scene pooled)."""
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    with fixed_style():
        for kind in ("shape", "texture"):
            pairs: list[Sequence[object]] = []
            for group in ("prompt", "scene"):
                part = result[group]
                assert isinstance(part, dict)
                pairs += part[f"{kind}_pairs"]
            if not pairs:
                continue
            seeds = result["seeds"]
            assert isinstance(seeds, list)
            figure = confusion_figure(pairs, f"{result['describer']}: {kind}s on {result['bench']}",
                                      f"held-out seeds {seeds[0]}-{seeds[1]} of every task and level; prompt "
                                      "pictures and workspace pooled; counts of objects matched to ground truth")
            path = folder / f"{stem}-{kind}.png"
            figure.savefig(path, format="png", dpi=DPI, metadata=PNG_METADATA)
            written.append(path)
    return written
