"""One sweep cell -> one record: model episodes through the planner, and the oracle / random / perfect-text baselines."""

from __future__ import annotations

import functools
import subprocess
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from nlap_local.eval.benches import KIT
from nlap_local.eval.fingerprint import Fingerprints
from nlap_local.eval.sweep import NO_CONDITION, ORACLE, PERFECT, RANDOM, Cell, SweepConfig

if TYPE_CHECKING:
    from nlap_local.backends.protocol import Backend, GenerationRequest, Sampling
    from nlap_local.eval.rollout import EpisodeRun

BASELINE_CONDITION = "zero_shot"  # the prompt the planner-path baselines render (its text is never read)
RANDOM_REASONING = ("Random baseline: every action is drawn uniformly from the schema-valid ones.",)


@functools.lru_cache(maxsize=1)
def provenance() -> dict[str, str]:
    """Package version and git revision (with "-dirty" when the tree has local changes), read once."""
    from nlap_local import __version__
    from nlap_local.core.paths import REPO_DIR

    def git(*args: str) -> str:
        try:
            done = subprocess.run(["git", *args], cwd=REPO_DIR, capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.SubprocessError):
            return ""
        return done.stdout.strip() if done.returncode == 0 else ""

    revision = git("rev-parse", "HEAD")
    if revision and git("status", "--porcelain", "--untracked-files=no"):
        revision += "-dirty"
    return {"package_version": __version__, "git_revision": revision or "unknown"}


def base_record(cell: Cell, settings: dict[str, Any]) -> dict[str, Any]:
    """The cell's identity, what produced it (fingerprint and settings, task version, packages) and provenance."""
    from nlap_local.core.packages import package_versions
    from nlap_local.eval.fingerprint import fingerprint
    from nlap_local.eval.store import RECORD_SCHEMA

    return {"schema": RECORD_SCHEMA, "task": cell.task, "task_version": settings.get("task_version"),
            "task_code": settings.get("task_code"), "level": cell.level, "seed": cell.seed, "model": cell.model,
            "condition": cell.condition, "describer": cell.describer, "bench": cell.bench,
            "fingerprint": fingerprint(settings), "settings": settings, "packages": package_versions(),
            **provenance()}


def run_oracle(cell: Cell, settings: dict[str, Any]) -> dict[str, Any]:
    """The bench's own privileged oracle (no text involved): the upper bound of the simulator."""
    from nlap_local.eval.benches import get_bench

    clock = time.perf_counter()
    episode = get_bench(cell.bench).run_oracle(cell.task, cell.level, cell.seed)
    total = time.perf_counter() - clock
    return {**base_record(cell, settings), "backend": "oracle", "model_sha256": "", "example_task": None,
            "prompt_hash": "", "raw_output": "", "plan": None, "plan_error": None, "valid_plan": True,
            "success": episode.success, "reason": None if episode.success else "oracle_failed",
            "detail": episode.reason, "steps": episode.steps, "prompt_tokens": 0, "completion_tokens": 0,
            "prompt_tokens_reused": 0, "finish_reason": "", "oracle_success": episode.success,
            "seconds": {"total": round(total, 4)}, "finished_at": _now()}


def random_reply(seed: int) -> Any:
    """A scripted reply function: a plan of uniformly random actions valid under the request's schema
    (ids among the scene's, integer points in the whole 2048 x 1024 space, 1 .. budget actions)."""
    import json

    import numpy as np

    from nlap_local.perception.description import SPACE_HEIGHT, SPACE_WIDTH
    from nlap_local.policy.nlap import format_output

    rng = np.random.default_rng([seed, 0x5EED])

    def reply(request: GenerationRequest) -> str:
        assert request.constraint is not None
        schema = json.loads(request.constraint.schema_json)["properties"]["actions"]
        item = schema["items"]["properties"]
        ids = item["target_object_id"].get("enum") or [0]
        kinds = item["action_type"]["enum"]
        count = int(rng.integers(1, schema.get("maxItems", 1) + 1))
        actions = [{"action_type": str(rng.choice(kinds)), "target_object_id": int(rng.choice(ids)),
                    "rotation": int(rng.integers(-180, 181)),
                    "from": {"x": int(rng.integers(0, SPACE_WIDTH + 1)), "y": int(rng.integers(0, SPACE_HEIGHT + 1))},
                    "to": {"x": int(rng.integers(0, SPACE_WIDTH + 1)), "y": int(rng.integers(0, SPACE_HEIGHT + 1))}}
                   for _ in range(count)]
        return format_output(actions, RANDOM_REASONING, "field")

    return reply


@dataclass
class PlannerCells:
    """Runs cells through the planner; holds at most one loaded model (cells come grouped by model)."""

    config: SweepConfig
    run_dir: Path
    factory: Callable[[str], Backend] | None = None  # model id -> backend (tests: a scripted one)
    _model: str | None = None
    _backend: Backend | None = None
    _sha: dict[str, str] = field(default_factory=dict)
    _fingerprints: Fingerprints | None = None

    def run(self, cell: Cell) -> dict[str, Any]:
        """Run one cell (a model or a planner-path baseline) and return its record."""
        from nlap_local.eval.decoding import merge
        from nlap_local.eval.rollout import run_episode
        from nlap_local.policy.nlap import PlannerConfig

        if self._fingerprints is None:
            self._fingerprints = Fingerprints(self.config)
        settings = self._fingerprints.settings(cell)
        if cell.model == ORACLE:
            return run_oracle(cell, settings)
        condition = BASELINE_CONDITION if cell.condition == NO_CONDITION else cell.condition
        sampling = merge(None if cell.is_baseline else cell.model, self.config.decoding)
        planner = PlannerConfig(condition, sampling=sampling)
        backend = self._backend_for(cell)
        clock = time.perf_counter()
        run = run_episode(cell.task, cell.level, cell.seed, backend, planner, describer=cell.describer,
                          bench=cell.bench, frames=self.config.gifs and self.config.transcripts)
        total = time.perf_counter() - clock
        record = record_from_run(cell, run, total, self._sha.get(cell.model, ""), settings, sampling)
        if self.config.transcripts:
            record["transcript"] = self._save(cell, run, record)
        return record

    def stream(self, cells: Sequence[Cell]) -> Iterator[dict[str, Any]]:
        """Records of model cells of one model, `config.parallel` episodes in flight (their LLM calls decoded
        together, or concurrent on a server), in the order they finish."""
        from nlap_local.eval.decoding import merge
        from nlap_local.eval.rollout import EpisodeCell, run_episodes
        from nlap_local.policy.nlap import PlannerConfig

        if len({c.model for c in cells}) > 1 or any(c.is_baseline for c in cells):
            raise ValueError("stream() runs model cells of one model")
        if self._fingerprints is None:
            self._fingerprints = Fingerprints(self.config)
        sampling = merge(cells[0].model, self.config.decoding)
        backend = self._backend_for(cells[0])
        assert backend is not None
        jobs = ((EpisodeCell(c.task, c.level, c.seed, c.describer, c.bench),
                 PlannerConfig(c.condition, sampling=sampling))
                for c in cells)
        for index, run in run_episodes(jobs, backend, frames=self.config.gifs and self.config.transcripts):
            cell = cells[index]
            record = record_from_run(cell, run, sum(run.seconds.values()), self._sha.get(cell.model, ""),
                                     self._fingerprints.settings(cell), sampling)
            if self.config.transcripts:
                record["transcript"] = self._save(cell, run, record)
            yield record

    def _backend_for(self, cell: Cell) -> Backend | None:
        if cell.model == PERFECT:
            return None
        if cell.model == RANDOM:
            from nlap_local.backends.scripted import ScriptedBackend

            return ScriptedBackend(random_reply(cell.seed), model_id=RANDOM)
        if cell.model != self._model:
            self.close()
            from nlap_local.backends.factory import load_backend
            from nlap_local.backends.options import LocalOptions
            from nlap_local.policy.policies import context_window

            window = self.config.n_ctx or context_window([c for c in self.config.conditions if c != NO_CONDITION])
            options = LocalOptions(sequences=self.config.parallel, n_ctx=window,
                                   batch_invariant=self.config.batch_invariant, speculate=self.config.speculate)
            self._backend = (self.factory(cell.model) if self.factory
                             else load_backend(cell.model, self.config.backend, options=options))
            self._model = cell.model
            self._sha[cell.model] = self._backend.model_sha256
        return self._backend

    def _save(self, cell: Cell, run: EpisodeRun, record: dict[str, Any]) -> str:
        from nlap_local.eval.transcript import save_run

        condition = "baseline" if cell.condition == NO_CONDITION else cell.condition
        from nlap_local.backends.modelref import model_slug
        from nlap_local.perception import describer_folder

        folder = self.run_dir / "transcripts" / model_slug(cell.model) / condition / describer_folder(cell.describer)
        if cell.bench != KIT:
            folder = folder / cell.bench
        keep = ("model", "model_sha256", "backend", "condition", "prompt_hash", "package_version", "git_revision")
        paths = save_run(run, folder, {k: record[k] for k in keep})
        return str(paths[0].relative_to(self.run_dir))

    def close(self) -> None:
        """Free the loaded model, if any."""
        if self._backend is not None:
            self._backend.close()
        self._backend, self._model = None, None


def record_from_run(cell: Cell, run: EpisodeRun, total: float, sha256: str, settings: dict[str, Any],
                    sampling: Sampling) -> dict[str, Any]:
    """The store record of one planner episode (`sampling`: the decoding settings it ran with)."""
    from nlap_local.eval.decoding import as_record

    result, outcome = run.result, run.outcome
    completion, plan = result.completion, result.plan
    seconds = {**{k: round(v, 4) for k, v in run.seconds.items()}, "total": round(total, 4),
               "prefill": round(completion.prefill_seconds, 4), "decode": round(completion.decode_seconds, 4)}
    return {**base_record(cell, settings), "backend": completion.backend, "model_sha256": sha256,
            "decoding": as_record(sampling),
            "example_task": result.prompt.example_task, "prompt_hash": result.prompt.template_hash,
            "raw_output": completion.text,
            "plan": {"reasoning": list(plan.reasoning), "actions": [a.to_dict() for a in plan.actions],
                     **({"matching": plan.matching} if plan.matching is not None else {})},
            "modes": run.modes, "constraint": run.constraint,
            **({"vote": result.vote.to_dict()} if result.vote else {}),
            "plan_error": plan.error, "valid_plan": plan.valid, "success": outcome.success,
            "reason": outcome.reason, "detail": outcome.detail, "steps": len(outcome.steps),
            "prompt_tokens": completion.prompt_tokens, "completion_tokens": completion.completion_tokens,
            "prompt_tokens_reused": completion.prompt_tokens_reused, "finish_reason": completion.finish_reason,
            "llm_calls": run.llm_calls, "oracle_success": run.oracle_success, "seconds": seconds,
            "finished_at": _now()}


def with_batching(record: dict[str, Any], config: SweepConfig) -> dict[str, Any]:
    """A record with the sweep's `parallel` (model episodes in flight) in its provenance, whether its text
    is batch-invariant (never a server's: it batches as it likes), and the guessed tokens a step llama.cpp
    decoded it with (`speculate`)."""
    from nlap_local.backends.ids import SERVER_BATCHED

    invariant = config.batch_invariant and record.get("backend") not in SERVER_BATCHED
    speculate = config.speculate if record.get("backend") == "llama_cpp" else 0
    return {**record, "parallel": config.parallel, "batch_invariant": invariant, "speculate": speculate}


def run_baseline_cell(config: SweepConfig, run_dir: str, cell: Cell) -> dict[str, Any]:
    """A worker process's entry: one baseline cell (no model is ever loaded by a worker)."""
    return PlannerCells(config, Path(run_dir)).run(cell)


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")
