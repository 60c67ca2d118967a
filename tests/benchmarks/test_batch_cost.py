"""The batch-cost benchmark: real llama.cpp rows timed, the ceiling worked out from them."""

from __future__ import annotations

import pytest

from nlap_local.backends.catalog import ModelEntry
from nlap_local.benchmarks.batch_cost import Costs, measure


def test_it_times_decode_steps_prefill_chunks_and_both_together(default_model: ModelEntry) -> None:
    from nlap_local.backends.fetch import (
        require_cached,  # the llama extra is part of make test: never skipped
    )

    costs = measure(str(require_cached(default_model)), default_model.id, [1, 2], [1, 8], context=48, steps=2,
                    repeats=1)
    assert set(costs.decode_step_ms) == {1, 2} and set(costs.prefill_chunk_ms) == {1, 8}
    assert set(costs.mixed_ms) == {"1+1", "1+8"}  # K = 1 where 8 is not measured
    assert all(t > 0 for t in (*costs.decode_step_ms.values(), *costs.prefill_chunk_ms.values()))
    document = costs.to_dict()
    assert document["decode_ms_per_token"][2] == pytest.approx(costs.decode_step_ms[2] / 2, abs=0.01)
    assert document["episodes_per_hour_ceiling"][1] > 0


def test_the_ceiling_is_the_episodes_token_work_at_the_measured_rates() -> None:
    costs = Costs("m", 2, 100, prefilled=400, completion=300, decode_step_ms={1: 10.0, 8: 40.0},
                  prefill_chunk_ms={1: 12.0, 64: 192.0})
    # K = 8: 300 tokens at 5 ms and 400 at the best chunk's 3 ms -> 2.7 s an episode
    assert costs.episodes_per_hour(8) == pytest.approx(3600 / 2.7)
    assert costs.episodes_per_hour(1) == pytest.approx(3600 / 4.2)


def test_the_cli_prints_one_table_per_model_and_refuses_a_bad_model(default_model: ModelEntry) -> None:
    import json
    import subprocess
    import sys

    base = [sys.executable, "-m", "nlap_local", "bench", "rows", "--ks", "1,2", "--chunks", "1,8", "--context", "48",
            "--steps", "2", "--repeats", "1"]
    done = subprocess.run([*base, "--model", default_model.id, "--json"], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    (result,) = json.loads(done.stdout)["results"]
    assert result["model"] == default_model.id and set(result["decode_step_ms"]) == {"1", "2"}
    table = subprocess.run([*base, "--model", default_model.id], capture_output=True, text=True, check=False)
    assert table.returncode == 0 and "episodes/h ceiling" in table.stdout
    bad = subprocess.run([*base, "--model", "no-such-model"], capture_output=True, text=True, check=False)
    assert bad.returncode == 2 and "Unknown model 'no-such-model'" in bad.stderr and "Traceback" not in bad.stderr
