"""`nlap eval --executor ray` on a real local Ray cluster (a head and a second node on 127.0.0.1): the same
records as the local executor, a worker node killed mid-run loses and doubles nothing, and a real model."""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from nlap_local.backends.errors import BackendError
from nlap_local.backends.protocol import GenerationRequest
from nlap_local.backends.scripted import ScriptedBackend
from nlap_local.core.errors import ConfigError, UnknownNameError
from nlap_local.eval.run import run_sweep, store_for
from nlap_local.eval.store import cell_key
from nlap_local.eval.sweep import SweepConfig, cells, load_sweep, validate
from nlap_local.policy.nlap import format_output

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]

MODEL = "smollm2-135m-instruct-q4_1"
# the same sweep through either executor; these differ by nature (when, where, how long)
VARYING = {"seconds", "finished_at", "ray_node", "transcript_bytes"}


def reply(request: GenerationRequest) -> str:
    """A plan that is a pure function of the request: the first scene id, picked at the middle of the table."""
    assert request.constraint is not None
    if os.environ.get("NLAP_TEST_SLOW_NODE"):  # the node the kill test removes: its unit is still running then
        time.sleep(2)
    ids = json.loads(request.constraint.schema_json)["properties"]["actions"]["items"]["properties"][
        "target_object_id"]["enum"]
    action = {"action_type": "pick_and_place", "target_object_id": ids[0], "rotation": 0,
              "from": {"x": 1024, "y": 400}, "to": {"x": 1100, "y": 500}}
    return format_output([action], ["the first object"], "field")


def scripted(model: str) -> ScriptedBackend:
    return ScriptedBackend(reply, model_id=model)


def broken(model: str) -> ScriptedBackend:
    raise BackendError(f"no weights for {model} on this node")


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    """A head and a second node, one CPU each, everything on loopback; `ray` connected to it."""
    # Ray then takes 127.0.0.1 for every node: the variable for the processes it starts, the constant for this one
    os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    import ray  # the ray extra is part of `make test`: missing it fails, never skips
    from ray._private import ray_constants
    from ray.cluster_utils import Cluster

    ray_constants.ENABLE_RAY_CLUSTER = False
    store = 80 * 1024 * 1024
    made = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "object_store_memory": store,
                                                          "include_dashboard": False})
    made.add_node(num_cpus=1, object_store_memory=store)
    ray.init(address=made.address, log_to_driver=False, namespace="nlap-tests")
    made.wait_for_nodes()
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the actors get `scripted` by value
    assert {n["NodeManagerAddress"] for n in ray.nodes()} == {"127.0.0.1"}
    yield made
    ray.shutdown()
    made.shutdown()


def slice_config(**changes: Any) -> SweepConfig:
    """16 episodes: 2 tasks x 4 seeds x 2 conditions, 2 in flight per actor."""
    return validate(replace(SweepConfig(tasks=("visual_manipulation", "rotate"), levels=("L1",), episodes=4,
                                        models=(MODEL,), conditions=("cot", "no_cot"), parallel=2,
                                        transcripts=True), **changes))


def comparable(run_dir: Path) -> dict[tuple[str, ...], dict[str, Any]]:
    records = store_for(run_dir).load(repair=False).records
    keys = [cell_key(r) for r in records]
    assert len(keys) == len(set(keys)), "a cell was recorded twice"
    return {cell_key(r): {k: v for k, v in r.items() if k not in VARYING} for r in records}


def test_ray_gives_the_local_executors_records(cluster: Any, tmp_path: Path) -> None:
    local, remote = tmp_path / "local", tmp_path / "ray"
    run_sweep(slice_config(), local, progress=False, factory=scripted)
    result = run_sweep(slice_config(executor="ray"), remote, progress=False, factory=scripted)
    assert result.ran == 16 and len(cells(slice_config())) == 16
    assert comparable(remote) == comparable(local)
    records = store_for(remote).load(repair=False).records
    for record in records:  # the driver wrote every transcript an actor made
        assert (remote / record["transcript"]).is_file()
    assert len({r["ray_node"] for r in records}) >= 1


def test_a_worker_node_killed_mid_run_loses_and_doubles_nothing(cluster: Any, tmp_path: Path,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    reference = tmp_path / "local"
    run_sweep(slice_config(parallel=1), reference, progress=False, factory=scripted)
    extra = cluster.add_node(num_cpus=1, object_store_memory=80 * 1024 * 1024,
                             env_vars={"NLAP_TEST_SLOW_NODE": "1"})
    cluster.wait_for_nodes()
    seen: list[dict[str, Any]] = []

    def kill_after_first(record: dict[str, Any]) -> None:
        seen.append(dict(record))
        if len(seen) == 1:
            cluster.remove_node(extra)  # its actor dies with whatever unit it holds

    run_dir = tmp_path / "ray"
    result = run_sweep(slice_config(executor="ray", parallel=1), run_dir, progress=False, factory=scripted,
                       on_record=kill_after_first)
    assert result.ran == 16 and len(seen) == 16
    assert "an actor died (ActorDiedError); its 2 episodes run again" in capsys.readouterr().err
    assert comparable(run_dir) == comparable(reference)  # every cell once, the same outcome
    # and a resume finds nothing left to do
    again = run_sweep(slice_config(executor="ray", parallel=1), run_dir, progress=False, factory=scripted)
    assert again.ran == 0 and again.skipped == 16


def test_a_real_model_through_ray_gives_the_local_records(cluster: Any, tmp_path: Path, default_model: Any) -> None:
    config = slice_config(tasks=("visual_manipulation",), episodes=2, conditions=("zero_shot",), parallel=1,
                          max_tokens=64)
    run_sweep(config, tmp_path / "local", progress=False)
    run_sweep(replace(config, executor="ray"), tmp_path / "ray", progress=False)
    local, remote = comparable(tmp_path / "local"), comparable(tmp_path / "ray")
    assert remote == local and len(remote) == 2  # greedy decoding: the same text on either node
    assert all(r["raw_output"] for r in remote.values())


def test_a_unit_that_fails_on_its_node_says_why_as_the_kit_does(cluster: Any, tmp_path: Path) -> None:
    with pytest.raises(BackendError, match="no weights for smollm2-135m-instruct-q4_1 on this node"):
        run_sweep(slice_config(executor="ray"), tmp_path, progress=False, factory=broken)


def test_the_executor_settings_are_checked(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="for the Ray executor"):
        slice_config(address="127.0.0.1:6379")
    with pytest.raises(UnknownNameError, match="dask"):
        slice_config(executor="dask")
    toml = tmp_path / "s.toml"
    toml.write_text('tasks = ["rotate"]\nmodels = ["oracle"]\nexecutor = "ray"\naddress = "auto"\n')
    loaded = load_sweep(toml)
    assert (loaded.executor, loaded.address) == ("ray", "auto")
    assert slice_config(executor="ray").to_dict()["executor"] == "ray"
