"""Golden episodes: seed 0 of every task x level must keep its objects and prompt unless changed on purpose.

Regenerate after a deliberate change of the generators (or of the sim's vocabulary sizes) with
`NLAP_REGEN_FIXTURES=1 pytest tests/tasks/test_golden.py` and review the diff.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from nlap_local.tasks import TASK_IDS, get_task
from nlap_local.tasks.pools import LEVEL_TASKS

GOLDEN = Path(__file__).resolve().parents[2] / "fixtures" / "tasks" / "golden_episodes.json"


def summary() -> dict[str, object]:
    out: dict[str, object] = {}
    for level in ("L1", "L2", "L3", "L4"):
        for task in TASK_IDS:
            if task not in LEVEL_TASKS[level]:
                continue
            spec = get_task(task).sample(0, level)
            out[f"{task}/{level}"] = {
                "prompt": spec.prompt.text,
                "objects": [[o.key, o.shape, o.texture, round(o.pose.x, 4), round(o.pose.y, 4)] for o in spec.objects],
                "assets": [[a.name, a.kind, [[o.shape, o.texture] for o in a.objects]] for a in spec.prompt.assets],
                "goals": len(spec.goals),
            }
    return out


def test_seed_zero_episodes_match_the_golden_file() -> None:
    current = summary()
    if os.environ.get("NLAP_REGEN_FIXTURES"):
        GOLDEN.write_text(json.dumps(current, indent=1) + "\n")
    golden = json.loads(GOLDEN.read_text())
    changed = sorted(k for k in current if current[k] != golden.get(k))
    assert not changed, f"episodes changed for {changed}; see this file's docstring to regenerate"
