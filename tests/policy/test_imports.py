"""Importing the planner stays light: no simulator, no model runtimes."""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("pybullet", "torch", "transformers", "llama_cpp", "llguidance")


def test_policy_imports_no_heavy_module() -> None:
    code = ("import sys, json; import nlap_local.policy, nlap_local.policy.nlap, nlap_local.policy.execute, "
            "nlap_local.eval.rollout, nlap_local.eval.perfect, nlap_local.eval.ceiling, "
            "nlap_local.eval.examples; print(json.dumps(sorted(sys.modules)))")
    loaded = set(json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                           check=True).stdout))
    assert not [m for m in loaded if m.split(".")[0] in HEAVY]
