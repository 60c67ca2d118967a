"""`nlap bench episode`: a sweep's episodes through the kit, each replayed on raw llama.cpp for the ratio."""

from __future__ import annotations

import cProfile
import io
import pstats
import resource
import statistics
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from nlap_local.eval.sweep import Cell, SweepConfig, cells

if TYPE_CHECKING:
    from collections.abc import Iterable, Iterator

    from nlap_local.backends.llamacpp import LlamaCppBackend
    from nlap_local.backends.protocol import Completion, GenerationRequest, LocalBackend


@dataclass(frozen=True)
class EpisodeTiming:
    """One episode: the kit's wall time, the part of it inside the model, and raw llama.cpp's time."""

    task: str
    condition: str
    seed: int
    prompt_tokens: int
    evaluated: int
    completion_tokens: int
    forced: int
    wall: float
    llm: float
    raw: float

    @property
    def rest(self) -> float:
        return self.wall - self.llm


class _Recorder:
    """Passes requests to the real backend and keeps the last prompt's token ids (timed apart)."""

    def __init__(self, inner: LocalBackend) -> None:
        self.inner = inner
        self.name, self.model_id, self.model_sha256 = inner.name, inner.model_id, inner.model_sha256
        self.capabilities = inner.capabilities
        self.prompt: list[int] = []
        self.completion: Any = None
        self.untimed = 0.0

    def generate(self, request: GenerationRequest) -> Completion:
        self.completion = self.inner.generate(request)
        clock = time.perf_counter()
        self.prompt = self.inner.tokenize_prompt(request)
        self.untimed += time.perf_counter() - clock
        return self.completion

    def close(self) -> None:
        """The bench closes the real backend itself."""


class _StreamRecorder:
    """Passes requests to the real backend, one at a time or as a stream (several in flight), and keeps
    the requests and completions by index, for the raw replay after the pass."""

    def __init__(self, inner: LlamaCppBackend) -> None:
        self.inner = inner
        self.name, self.model_id, self.model_sha256 = inner.name, inner.model_id, inner.model_sha256
        self.capabilities, self.sequences = inner.capabilities, inner.sequences
        self.requests: list[GenerationRequest] = []
        self.completions: dict[int, Completion] = {}

    def generate(self, request: GenerationRequest) -> Completion:
        """One at a time (the K = 1 path)."""
        self.requests.append(request)
        completion = self.inner.generate(request)
        self.completions[len(self.requests) - 1] = completion
        return completion

    def generate_stream(self, requests: Iterable[GenerationRequest]) -> Iterator[tuple[int, Completion | Exception]]:
        def kept() -> Iterator[GenerationRequest]:
            for request in requests:
                self.requests.append(request)
                yield request

        for index, completion in self.inner.generate_stream(kept()):
            if not isinstance(completion, Exception):
                self.completions[index] = completion
            yield index, completion

    def close(self) -> None:
        """The bench closes the real backend itself."""


def bench_cells(config: SweepConfig, model: str, episodes: int) -> list[Cell]:
    """The first `episodes` model cells of the sweep, in run order."""
    chosen = [c for c in cells(replace(config, models=(model,)))][:episodes]
    if not chosen:
        raise ValueError("the sweep has no model episodes")
    return chosen


def measure(config: SweepConfig, model: str, episodes: int, repeats: int, *, fast_forward: bool = True,
            profile: Path | None = None, progress: Any = None) -> dict[str, Any]:
    """Run the episodes `repeats` times (fresh KV state each time); after each kit episode, replay its
    token work on raw llama.cpp. Model loading is timed apart."""
    from nlap_local.backends.fetch import require_cached
    from nlap_local.backends.llamacpp import LlamaCppBackend
    from nlap_local.backends.modelref import resolve_model
    from nlap_local.backends.options import LocalOptions
    from nlap_local.backends.raw_llama import RawLlama
    from nlap_local.eval.runner import PlannerCells
    from nlap_local.eval.store import RecordStore

    entry = resolve_model(model)
    chosen = bench_cells(config, entry.ref, episodes)
    clock = time.perf_counter()
    backend = LlamaCppBackend.from_entry(entry, LocalOptions(fast_forward=fast_forward))
    load_s = time.perf_counter() - clock
    raw = RawLlama(require_cached(entry), backend.n_ctx, backend.threads)
    recorder = _Recorder(backend)
    profiler = cProfile.Profile() if profile else None
    passes: list[list[EpisodeTiming]] = []
    try:
        with tempfile.TemporaryDirectory(prefix="nlap-bench-") as scratch:
            for rep in range(repeats):
                backend.reset()
                run_dir = Path(scratch) / f"pass{rep}"
                runner = PlannerCells(replace(config, models=(entry.ref,), parallel=1), run_dir,
                                      factory=lambda _: recorder)
                store = RecordStore(run_dir / "records.jsonl")
                timings = []
                for i, cell in enumerate(chosen):
                    if progress:
                        progress(f"bench episode: pass {rep + 1}/{repeats}, episode {i + 1}/{len(chosen)} "
                                 f"({cell.task} {cell.condition} seed {cell.seed})")
                    recorder.untimed = 0.0
                    if profiler and rep == 0:
                        profiler.enable()
                    clock = time.perf_counter()
                    record = runner.run(cell)
                    store.append(record)
                    wall = time.perf_counter() - clock - recorder.untimed
                    if profiler and rep == 0:
                        profiler.disable()
                    done = recorder.completion
                    base = raw.replay(recorder.prompt, done.prompt_tokens_reused, list(done.token_ids),
                                      done.completion_tokens)
                    timings.append(EpisodeTiming(cell.task, cell.condition, cell.seed, done.prompt_tokens,
                                                 done.prompt_tokens_evaluated, done.completion_tokens,
                                                 done.forced_tokens, wall,
                                                 done.prefill_seconds + done.decode_seconds, base.total))
                passes.append(timings)
    finally:
        backend.close()
        raw.close()
    result = summarize(passes)
    result.update({"model": entry.ref, "threads": backend.threads, "fast_forward": fast_forward,
                   "capabilities": backend.capabilities.to_dict(),
                   "episodes": len(chosen), "repeats": repeats, "load_s": round(load_s, 2),
                   "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)})
    if profiler and profile:
        profiler.dump_stats(str(profile))
        result["profile"] = {"file": str(profile), "top": top_functions(profiler)}
    return result


def measure_parallel(config: SweepConfig, model: str, episodes: int, repeats: int, parallel: int, *,
                     fast_forward: bool = True, invariant: bool = False, speculate: int = 0, raw: bool = True,
                     progress: Any = None) -> dict[str, Any]:
    """The slice with `parallel` episodes in flight, `repeats` times (the batch context's held prefix
    forgotten before each): wall time and throughput of the whole slice, the rows the batch context
    decoded by kind, and raw llama.cpp replaying the same token work through the same K-slot schedule
    (`raw_llama.RawBatchLlama`). `invariant`: the batch-invariant mode, the replay too. `speculate`: up to that
    many looked-up guesses a step (no raw replay: it has no guesses to replay). Model loading apart."""
    from nlap_local.backends.fetch import require_cached
    from nlap_local.backends.llamacpp import LlamaCppBackend
    from nlap_local.backends.modelref import resolve_model
    from nlap_local.backends.options import LocalOptions
    from nlap_local.backends.raw_llama import RawBatchLlama
    from nlap_local.core.hashing import sha256_text
    from nlap_local.eval.runner import PlannerCells

    entry = resolve_model(model)
    chosen = bench_cells(config, entry.ref, episodes)
    clock = time.perf_counter()
    backend = LlamaCppBackend.from_entry(entry, LocalOptions(fast_forward=fast_forward, sequences=parallel,
                                                             batch_invariant=invariant, speculate=speculate))
    raw = raw and not speculate
    load_s = time.perf_counter() - clock
    walls, raws, serials, tokens = [], [], [], {}
    outputs: dict[str, str] = {}  # cell -> hash of its raw output, to count what differs between K
    try:
        with tempfile.TemporaryDirectory(prefix="nlap-bench-") as scratch:
            for rep in range(repeats):
                backend.reset()
                recorder = _StreamRecorder(backend)

                def serve(_: str, recorder: _StreamRecorder = recorder) -> Any:
                    return recorder

                runner = PlannerCells(replace(config, models=(entry.ref,), parallel=parallel,
                                              batch_invariant=invariant),
                                      Path(scratch) / f"pass{rep}", factory=serve)
                clock = time.perf_counter()
                solved, serial = 0, 0.0
                for done, record in enumerate(runner.stream(chosen), 1):
                    solved += bool(record["success"])
                    # building and describing the scene, and executing the plan, run between decode steps
                    serial += record["seconds"].get("describe", 0.0) + record["seconds"].get("execute", 0.0)
                    outputs[f"{record['task']}/{record['condition']}/{record['seed']}"] = sha256_text(
                        record["raw_output"])[:12]
                    if progress:
                        progress(f"bench episode: pass {rep + 1}/{repeats}, {done}/{len(chosen)} episodes done "
                                 f"({parallel} in flight)")
                walls.append(time.perf_counter() - clock)
                serials.append(serial)
                jobs = [(backend.tokenize_prompt(r), list(recorder.completions[i].token_ids))
                        for i, r in enumerate(recorder.requests)]
                tokens = {"prompt_tokens": sum(len(p) for p, _ in jobs),
                          "completion_tokens": sum(len(c) for _, c in jobs),
                          "prompt_tokens_evaluated": sum(c.prompt_tokens_evaluated for c in recorder.completions.values()),
                          "forced_tokens": sum(c.forced_tokens for c in recorder.completions.values())}
                if raw:
                    if progress:
                        progress(f"bench episode: pass {rep + 1}/{repeats}, raw llama.cpp replay")
                    replay = RawBatchLlama(require_cached(entry), backend.n_ctx, parallel, backend.threads,
                                           invariant=invariant)
                    try:
                        raws.append(replay.replay(jobs))
                    finally:
                        replay.close()
        rows, accepted = backend.batch_rows(), backend.drafts_accepted()
    finally:
        backend.close()
    wall = statistics.median(walls)
    result: dict[str, Any] = {
        "model": entry.ref, "threads": backend.threads, "parallel": parallel, "fast_forward": fast_forward,
        "batch_invariant": invariant, "speculate": speculate, "rows": rows, "drafts_accepted": accepted,
        "row_shares": {k: v / max(1, sum(rows.values())) for k, v in rows.items()},
        "episodes": len(chosen), "repeats": repeats, "load_s": round(load_s, 2), "wall_s": round(wall, 2),
        "wall_per_pass": [round(w, 2) for w in walls], "scene_s": round(statistics.median(serials), 2),
        "episodes_per_hour": round(3600 * len(chosen) / wall, 1),
        "completion_tokens_per_s": round(tokens["completion_tokens"] / wall, 1), **tokens, "solved": solved,
        "outputs": dict(sorted(outputs.items())),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)}
    if raws:
        result.update({"raw_s": round(statistics.median(raws), 2), "raw_per_pass": [round(r, 2) for r in raws],
                       "wall_over_raw": round(wall / statistics.median(raws), 4)})
    return result


def summarize(passes: list[list[EpisodeTiming]]) -> dict[str, Any]:
    """Per-episode medians over passes, and totals of those medians (one slow pass moves neither much:
    this machine has spikes that double one episode's time)."""
    rows: list[dict[str, Any]] = []
    sums = [0.0, 0.0, 0.0]
    for i, first in enumerate(passes[0]):
        runs = [p[i] for p in passes]

        def med(key: str, runs: list[EpisodeTiming] = runs) -> float:
            return statistics.median(getattr(r, key) for r in runs)

        wall, llm, raw = med("wall"), med("llm"), med("raw")
        sums = [sums[0] + wall, sums[1] + llm, sums[2] + raw]
        rows.append({"task": first.task, "condition": first.condition, "seed": first.seed,
                     "prompt_tokens": first.prompt_tokens, "evaluated": first.evaluated,
                     "completion_tokens": first.completion_tokens, "forced": first.forced,
                     "wall_s": round(wall, 3), "llm_s": round(llm, 3), "rest_s": round(wall - llm, 3),
                     "raw_s": round(raw, 3), "wall_over_raw": round(wall / raw, 3)})
    wall, llm, raw = sums
    totals = {"wall_s": round(wall, 3), "llm_s": round(llm, 3), "rest_s": round(wall - llm, 3), "raw_s": round(raw, 3),
              "wall_over_raw": round(wall / raw, 4), "llm_over_raw": round(llm / raw, 4),
              "rest_share": round((wall - llm) / wall, 4)}
    per_pass = [round(sum(t.wall for t in p) / sum(t.raw for t in p), 4) for p in passes]
    return {"median": totals, "wall_over_raw_per_pass": per_pass, "rows": rows,
            "prompt_tokens": sum(t.prompt_tokens for t in passes[0]),
            "prompt_tokens_evaluated": sum(t.evaluated for t in passes[0]),
            "completion_tokens": sum(t.completion_tokens for t in passes[0]),
            "forced_tokens": sum(t.forced for t in passes[0])}


def top_functions(profiler: cProfile.Profile, count: int = 12) -> list[dict[str, Any]]:
    """The functions with the most time of their own (tottime), for the bench's summary."""
    stats = pstats.Stats(profiler, stream=io.StringIO())
    entries = []
    for (filename, line, name), (_, calls, tottime, cumtime, _) in stats.stats.items():  # type: ignore[attr-defined]
        entries.append({"function": f"{Path(filename).name}:{line}({name})", "calls": calls,
                        "tottime_s": round(tottime, 3), "cumtime_s": round(cumtime, 3)})
    return sorted(entries, key=lambda e: -e["tottime_s"])[:count]
