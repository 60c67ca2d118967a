"""Backend benchmark worker: one model and backend per process (for a clean peak RSS), JSON on stdout."""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import sys
import time
from typing import Any

from nlap_local.backends.constraint import OutputConstraint
from nlap_local.backends.options import LocalOptions
from nlap_local.backends.protocol import Completion, GenerationRequest, LocalBackend, Sampling

SYSTEM = (
    "You are the planner of a robot arm above a table seen from the front camera (x 0-2048 left to right, "
    "y 0-1024 top to bottom). You receive a list of objects and an instruction, think about it, and answer "
    "with a JSON action plan. Each action is pick_and_place (suction cup) or sweep (spatula), with the id "
    "of the object to move, a rotation in degrees and the from/to pixel positions.\n\n"
    "Example.\nObjects: id 1 red heart at (300, 400); id 2 wooden frame at (1600, 500).\n"
    "Instruction: Put the red heart into the frame.\n"
    'Answer: {"actions": [{"action_type": "pick_and_place", "target_object_id": 1, "rotation": 0, '
    '"from": {"x": 300, "y": 400}, "to": {"x": 1600, "y": 500}}]}'
)
SCENES = [
    "Objects: id 3 red block at (400, 300); id 5 blue bowl at (1500, 700); id 7 green star at (900, 500).\n"
    "Instruction: Put the red block into the blue bowl, then put the green star into the blue bowl.",
    "Objects: id 4 yellow ring at (200, 800); id 6 purple pan at (1200, 300); id 8 striped cube at (700, 650).\n"
    "Instruction: Put the striped cube into the purple pan.",
]


def plan_schema(ids: list[int], max_actions: int = 3) -> dict[str, Any]:
    """An action-plan schema like the planner's (the planner owns the real one)."""
    point = {"type": "object", "additionalProperties": False, "required": ["x", "y"],
             "properties": {"x": {"type": "integer", "minimum": 0, "maximum": 2048},
                            "y": {"type": "integer", "minimum": 0, "maximum": 1024}}}
    action = {"type": "object", "additionalProperties": False,
              "required": ["action_type", "target_object_id", "rotation", "from", "to"],
              "properties": {"action_type": {"enum": ["pick_and_place", "sweep"]},
                             "target_object_id": {"enum": ids},
                             "rotation": {"type": "integer", "minimum": -180, "maximum": 180},
                             "from": point, "to": point}}
    return {"type": "object", "additionalProperties": False, "required": ["actions"],
            "properties": {"actions": {"type": "array", "items": action, "minItems": 1, "maxItems": max_actions}}}


def _run(backend: LocalBackend, scene: str, constraint: OutputConstraint | None, tokens: int, fresh: bool) -> Completion:
    if fresh:
        backend.reset()
    request = GenerationRequest.chat(scene, system=SYSTEM, constraint=constraint, sampling=Sampling(max_tokens=tokens))
    return backend.generate(request)


def measure(model_id: str, backend_name: str, tokens: int, repeats: int) -> dict[str, Any]:
    """Load, warm up, then time free and constrained generation (with fast-forward where the backend has
    it, and one step per token) and a prefix-reusing request."""
    from nlap_local.backends.factory import load_local_backend

    start = time.perf_counter()
    backend = load_local_backend(model_id, backend_name, options=LocalOptions())
    load_s = time.perf_counter() - start
    constraint = OutputConstraint.from_schema(plan_schema([3, 5, 7]), name="plan")
    _run(backend, SCENES[0], constraint, 8, fresh=True)  # builds the llguidance tokenizer and grammar
    free = [_run(backend, SCENES[0], None, tokens, fresh=True) for _ in range(repeats)]
    constrained = [_run(backend, SCENES[0], constraint, tokens, fresh=True) for _ in range(repeats)]
    stepwise = None
    if backend.capabilities.fast_forward and backend.fast_forward:  # the masks' cost alone: one step per token
        backend.fast_forward = False
        runs = [_run(backend, SCENES[0], constraint, tokens, fresh=True) for _ in range(repeats)]
        backend.fast_forward = True
        stepwise = statistics.median(c.decode_tokens_per_second for c in runs)
    reuse = _run(backend, SCENES[1], None, 8, fresh=False)  # same system prompt and example as before
    free_decode = statistics.median(c.decode_tokens_per_second for c in free)
    cons_decode = statistics.median(c.decode_tokens_per_second for c in constrained)
    backend.close()
    return {
        "model": model_id, "backend": backend.name, "threads": backend.threads,
        "capabilities": backend.capabilities.to_dict(),
        "load_s": round(load_s, 2), "prompt_tokens": free[0].prompt_tokens,
        "prefill_tok_s": round(statistics.median(c.prefill_tokens_per_second for c in free), 1),
        "decode_free_tok_s": round(free_decode, 1),
        "decode_constrained_tok_s": round(cons_decode, 1),
        "constrained_ratio": round(cons_decode / free_decode, 3) if free_decode else None,
        "decode_constrained_stepwise_tok_s": round(stepwise, 1) if stepwise else None,
        "stepwise_ratio": round(stepwise / free_decode, 3) if stepwise and free_decode else None,
        "free_tokens": free[0].completion_tokens, "constrained_tokens": constrained[0].completion_tokens,
        "constrained_valid": all(c.validation_error is None for c in constrained if c.finish_reason == "stop"),
        "reuse_prompt_tokens": reuse.prompt_tokens, "reuse_saved_tokens": reuse.prompt_tokens_reused,
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
    }


def main(argv: list[str] | None = None) -> None:
    """`python -m nlap_local.benchmarks.backends --model ID --backend NAME`: one JSON line on stdout."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", required=True)
    parser.add_argument("--backend", required=True)
    parser.add_argument("--tokens", type=int, default=96)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args(argv)
    try:
        result = measure(args.model, args.backend, args.tokens, args.repeats)
    except Exception as exc:  # reported as a row; the parent shows it
        result = {"model": args.model, "backend": args.backend, "error": f"{type(exc).__name__}: {exc}"}
    sys.stdout.write(json.dumps(result) + "\n")


if __name__ == "__main__":
    main()
