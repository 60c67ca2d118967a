"""A task's identity for records: an explicit version, and a hash of the code its sampling and checks run."""

from __future__ import annotations

from nlap_local.tasks import TASK_IDS, TASKS, get_task
from nlap_local.tasks.version import code_digest, code_hash, code_modules, normalized_code

CODE = '''"""A module."""

import math


def f(x):
    """Doc."""
    # why
    return math.sqrt(x)
'''


def test_comments_docstrings_and_layout_do_not_count_but_code_does() -> None:
    base = code_digest({"m": normalized_code(CODE)})
    reworded = CODE.replace('"""Doc."""', '"""Other words."""').replace("# why", "# because").replace(
        "return math.sqrt(x)", "return   math.sqrt( x )")
    assert code_digest({"m": normalized_code(reworded)}) == base
    assert code_digest({"m": normalized_code(CODE.replace("sqrt", "exp"))}) != base
    assert code_digest({"m": normalized_code(CODE), "n": normalized_code("y = 1\n")}) != base


def test_the_hash_covers_the_shared_success_rules_and_not_the_physics() -> None:
    modules = code_modules("nlap_local.tasks.rotate")
    for shared in ("tasks.base", "tasks.goals", "tasks.pools", "tasks.placement", "tasks.spec", "tasks.episode",
                   "sim.vocab"):
        assert f"nlap_local.{shared}" in modules
    assert "nlap_local.tasks.rotate" in modules
    assert not any(m.startswith(("nlap_local.sim.world", "nlap_local.sim.effectors", "nlap_local.policy"))
                   for m in modules)
    assert "nlap_local.tasks.sweeping" in code_modules("nlap_local.tasks.sweep_without_touching")
    assert "nlap_local.tasks.sweeping" not in modules


def test_every_task_declares_an_integer_version_and_hashes_distinctly() -> None:
    hashes = set()
    for task_id in TASK_IDS:
        task = get_task(task_id)
        assert "version" in type(task).__dict__, f"{task_id} must declare its own version"
        assert isinstance(task.version, int) and task.version >= 1
        digest = code_hash(TASKS[task_id].partition(":")[0])
        assert len(digest) == 12
        hashes.add(digest)
    assert len(hashes) == len(TASK_IDS)  # each task's own module is part of its hash
