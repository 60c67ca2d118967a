"""The paper's published success rates (NLaP, Mikami et al. 2024, Tables 1-2), for reports to sit beside."""

from __future__ import annotations

from dataclasses import dataclass

PAPER_COLUMNS = ("VIMA 200M", "Instruct2Act", "NLaP w/o CoT", "NLaP")


@dataclass(frozen=True)
class PaperRow:
    """One task's published success rates in percent, in PAPER_COLUMNS order."""

    number: int
    task: str
    rates: tuple[int, int, int, int]


# Placement generalization (VIMA-Bench L1), GPT-3.5-turbo-1106, >= 30 episodes per task.
PLACEMENT = (
    PaperRow(1, "visual_manipulation", (100, 91, 93, 100)),
    PaperRow(2, "scene_understanding", (100, 81, 60, 67)),
    PaperRow(3, "rotate", (100, 98, 93, 93)),
    PaperRow(4, "rearrange", (100, 79, 52, 73)),
    PaperRow(5, "rearrange_then_restore", (57, 72, 25, 73)),
    PaperRow(6, "novel_adj", (100, 82, 13, 43)),
    PaperRow(7, "novel_noun", (100, 88, 8, 80)),
    PaperRow(11, "follow_order", (77, 72, 0, 0)),
    PaperRow(12, "sweep_without_exceeding", (93, 68, 17, 47)),
    PaperRow(15, "same_shape", (97, 78, 10, 80)),
    PaperRow(16, "manipulate_old_neighbor", (77, 64, 8, 20)),
    PaperRow(17, "pick_in_order_then_restore", (43, 85, 10, 30)),
)
PLACEMENT_AVERAGE = (87, 80, 32, 59)

# Novel task generalization (L4).
NOVEL_TASK = (
    PaperRow(10, "follow_motion", (0, 35, 0, 12)),
    PaperRow(13, "sweep_without_touching", (0, 0, 0, 3)),
    PaperRow(14, "same_texture", (95, 80, 3, 71)),
)
NOVEL_TASK_AVERAGE = (32, 38, 1, 29)

# The 15 tasks of the paper's tables (twist and novel_adj_and_noun were excluded by the paper).
PAPER_TASKS = tuple(row.task for row in PLACEMENT + NOVEL_TASK)
