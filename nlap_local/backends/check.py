"""`check_backend`: the conformance checks a backend author runs on their backend, as a readable report."""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import replace

from nlap_local.backends.capabilities import CONSTRAINT_MODES, Capabilities
from nlap_local.backends.check_report import BackendReport, CheckResult, Status
from nlap_local.backends.constraint import OutputConstraint, ReasoningPrefix
from nlap_local.backends.errors import ConstraintError
from nlap_local.backends.ids import BACKEND_IDS
from nlap_local.backends.protocol import (
    Backend,
    Completion,
    GenerationRequest,
    ImagePart,
    LocalBackend,
    Message,
    Sampling,
    TextPart,
)

ANSWER_SCHEMA = {"type": "object", "additionalProperties": False, "required": ["answer"],
                 "properties": {"answer": {"enum": ["yes", "no"]}}}
SYSTEM = "You look at a robot's table and answer questions about it."
QUESTION = ('Objects: id 3 red block at (400, 300); id 5 blue bowl at (1500, 700).\n'
            'Is there a red block on the table? Answer with {"answer": "yes"} or {"answer": "no"}.')
VALIDATION_KINDS = ("no_delimiter", "invalid_json", "schema")
SHA256 = re.compile(r"^[0-9a-f]{64}$")


def _picture() -> bytes:
    """A 16 x 16 red PNG, the picture the images check sends."""
    import io

    from PIL import Image

    out = io.BytesIO()
    Image.new("RGB", (16, 16), (200, 30, 30)).save(out, format="PNG")
    return out.getvalue()


class _Failed(Exception):
    """A check that found something wrong; the message is the reason."""


class _Skipped(Exception):
    """A check that does not apply to this backend; the message says why."""


def default_requests() -> tuple[GenerationRequest, GenerationRequest]:
    """The greedy requests the checks send: one under a small yes/no schema, one free."""
    constraint = OutputConstraint.from_schema(ANSWER_SCHEMA, name="answer")
    return (GenerationRequest.chat(QUESTION, system=SYSTEM, constraint=constraint, sampling=Sampling(max_tokens=48)),
            GenerationRequest.chat("Say hello to the robot.", system=SYSTEM, sampling=Sampling(max_tokens=12)))


def check_backend(backend: Backend, *, constrained: GenerationRequest | None = None,
                  free: GenerationRequest | None = None, close: bool = True) -> BackendReport:
    """Run every conformance check on `backend` and return the report (it never raises for a failed check:
    call `report.raise_for_failures()` or assert `report.ok`, printing `str(report)`).

    The checks send a handful of short greedy requests (`constrained` must carry an output constraint,
    `free` must not; defaults: `default_requests()`) and compare what comes back with what the backend's
    `capabilities` claim. With `close` (the default) the backend is closed twice at the end, since close
    must be idempotent; pass `close=False` to keep using it.
    """
    default_constrained, default_free = default_requests()
    constrained, free = constrained or default_constrained, free or default_free
    if constrained.constraint is None or free.constraint is not None:
        raise ValueError("check_backend needs `constrained` with an output constraint and `free` without one")
    if constrained.sampling.temperature != 0 or free.sampling.temperature != 0:
        raise ValueError("check_backend's requests must be greedy (temperature 0)")
    return _Checks(backend, constrained, free).run(close)


class _Checks:
    """One run of the checks; generations are made once and shared by the checks that read them."""

    def __init__(self, backend: Backend, constrained: GenerationRequest, free: GenerationRequest) -> None:
        self.backend = backend
        self.constrained = constrained
        self.free = free
        self.caps = Capabilities()
        self.local: LocalBackend | None = backend if isinstance(backend, LocalBackend) else None
        self.done: dict[str, Completion] = {}

    def run(self, close: bool) -> BackendReport:
        checks: list[tuple[str, Callable[[], str]]] = [
            ("identity", self.identity), ("capabilities", self.capabilities), ("local_surface", self.local_surface),
            ("constrained_output", self.constrained_output), ("free_output", self.free_output),
            ("deterministic", self.deterministic), ("prefix_reuse", self.prefix_reuse),
            ("seeded_sampling", self.seeded_sampling), ("free_reasoning", self.free_reasoning),
            ("images", self.images), ("counts_and_timings", self.counts_and_timings),
            ("token_ids", self.token_ids),
        ]
        if close:
            checks.append(("close", self.close))
        results = [_result(name, check) for name, check in checks]
        if not close:
            results.append(CheckResult("close", "skip", "close=False: the caller keeps using the backend"))
        caps_ok = results[1].status == "pass"
        return BackendReport(str(getattr(self.backend, "name", "?")), str(getattr(self.backend, "model_id", "?")),
                             self.caps if caps_ok else None, tuple(results))

    def generate(self, key: str, request: GenerationRequest) -> Completion:
        """The completion for `key`, generated on first use (a backend error fails every check that needs it)."""
        if key not in self.done:
            try:
                self.done[key] = self.backend.generate(request)
            except Exception as exc:
                raise _Failed(f"generate({key}) raised {type(exc).__name__}: {exc}") from exc
        return self.done[key]

    def cold_then_warm(self) -> tuple[Completion, Completion]:
        """The constrained request twice, the first from an empty KV state where the backend has one."""
        if self.local is not None and "first" not in self.done:
            self.local.reset()
        return self.generate("first", self.constrained), self.generate("second", self.constrained)

    def identity(self) -> str:
        b = self.backend
        for field in ("name", "model_id"):
            value = getattr(b, field, None)
            if not isinstance(value, str) or not value:
                raise _Failed(f"backend.{field} must be a non-empty string, not {value!r}")
        sha = getattr(b, "model_sha256", None)
        if not isinstance(sha, str) or not (sha == "" or SHA256.match(sha)):
            raise _Failed(f"backend.model_sha256 must be 64 lower-case hex digits (or '' when unknown), not {sha!r}")
        if self.local is not None and not sha:
            raise _Failed("a local backend knows its weights: model_sha256 must be the file's sha256, not ''")
        known = "" if b.name in BACKEND_IDS else f" (not in ids.BACKEND_IDS {BACKEND_IDS}: load_backend cannot build it)"
        return f"name {b.name!r}{known}, model_id {b.model_id!r}, model_sha256 {sha[:12] + '...' if sha else 'unknown'}"

    def capabilities(self) -> str:
        caps = getattr(self.backend, "capabilities", None)
        if not isinstance(caps, Capabilities):
            raise _Failed(f"backend.capabilities must be a Capabilities record, not {type(caps).__name__}")
        if caps.constraint not in CONSTRAINT_MODES:
            raise _Failed(f"capabilities.constraint {caps.constraint!r} is not one of {CONSTRAINT_MODES}")
        self.caps = caps
        claimed = [k for k, v in caps.to_dict().items() if v is True]
        return f"constraint {caps.constraint!r}; claims {', '.join(claimed) or 'nothing else'}"

    def local_surface(self) -> str:
        b = self.local
        if b is None:
            raise _Skipped("not a LocalBackend (no tokenize_prompt, reset, threads, fast_forward)")
        if not isinstance(b.threads, int) or isinstance(b.threads, bool) or b.threads < 1:
            raise _Failed(f"threads must be a positive int, not {b.threads!r}")
        if not isinstance(b.fast_forward, bool):
            raise _Failed(f"fast_forward must be a bool, not {b.fast_forward!r}")
        if b.fast_forward and not self.caps.fast_forward:
            raise _Failed("fast_forward is on, but capabilities.fast_forward says the backend cannot do it")
        tokens = b.tokenize_prompt(self.constrained)
        if not tokens or not all(isinstance(t, int) and not isinstance(t, bool) and t >= 0 for t in tokens):
            raise _Failed(f"tokenize_prompt must give a non-empty list of token ids, not {tokens[:8]!r}...")
        first, _ = self.cold_then_warm()
        if first.prompt_tokens != len(tokens):
            raise _Failed(f"tokenize_prompt gave {len(tokens)} tokens, but generate counted {first.prompt_tokens}")
        return f"{b.threads} threads, fast_forward {b.fast_forward}, tokenize_prompt matches ({len(tokens)} tokens)"

    def constrained_output(self) -> str:
        first, _ = self.cold_then_warm()
        assert self.constrained.constraint is not None
        parsed, error = self.constrained.constraint.check(first.text)
        if (first.parsed is None) == (first.validation_error is None):
            raise _Failed("exactly one of parsed and validation_error must be set under a constraint, "
                          f"got parsed={first.parsed!r}, validation_error={first.validation_error!r}")
        if (parsed is None) != (first.parsed is None) or (parsed is not None and parsed != first.parsed):
            raise _Failed(f"the completion's parsed/validation_error disagree with validating its text {first.text!r} "
                          f"again ({error or parsed})")
        if first.validation_error is not None:
            if first.validation_kind not in VALIDATION_KINDS:
                raise _Failed(f"validation_kind {first.validation_kind!r} is not one of {VALIDATION_KINDS}")
            if self.caps.constraint != "none":
                raise _Failed(f"the constraint is enforced ({self.caps.constraint!r}) but the reply fails it "
                              f"(finish {first.finish_reason}): {first.validation_error} Text: {first.text!r}")
            return f"reply fails the schema, explained ({first.validation_kind}); allowed, nothing enforces it"
        if first.finish_reason != "stop":
            raise _Failed(f"a complete, valid reply must finish with 'stop', not {first.finish_reason!r}")
        return f"valid under {self.caps.constraint!r}: {first.text!r}"

    def free_output(self) -> str:
        done = self.generate("free", self.free)
        if done.parsed is not None or done.validation_error is not None:
            raise _Failed("an unconstrained completion must have neither parsed nor validation_error")
        if done.finish_reason not in ("stop", "length"):
            raise _Failed(f"finish_reason must be 'stop' or 'length', not {done.finish_reason!r}")
        if done.completion_tokens > self.free.sampling.max_tokens:
            raise _Failed(f"{done.completion_tokens} completion tokens exceed max_tokens {self.free.sampling.max_tokens}")
        return f"finish {done.finish_reason} after {done.completion_tokens} tokens: {done.text!r}"

    def deterministic(self) -> str:
        if not self.caps.deterministic:
            raise _Skipped("capabilities.deterministic is False")
        first, second = self.cold_then_warm()
        if first.text != second.text:
            raise _Failed(f"the same greedy request gave {first.text!r}, then {second.text!r}")
        return "the same greedy request gave the same text" + (" from a cold and a warm cache" if self.local is not None else "")

    def prefix_reuse(self) -> str:
        if not self.caps.prefix_reuse:
            raise _Skipped("capabilities.prefix_reuse is False")
        first, second = self.cold_then_warm()
        if self.local is not None and first.prompt_tokens_reused != 0:
            raise _Failed(f"after reset() the prompt must be evaluated in full, but {first.prompt_tokens_reused} "
                          "tokens were reused")
        if second.prompt_tokens_reused <= 0:
            raise _Failed("the same prompt twice reused no prompt tokens the second time")
        return f"the repeated prompt reused {second.prompt_tokens_reused} of {second.prompt_tokens} tokens"

    def seeded_sampling(self) -> str:
        if not self.caps.seeded_sampling:
            raise _Skipped("capabilities.seeded_sampling is False")
        sampled = replace(self.free, sampling=replace(self.free.sampling, temperature=0.9, top_p=0.95, seed=7))
        first, second = self.generate("sampled", sampled), self.generate("sampled again", sampled)
        if first.text != second.text:
            raise _Failed(f"temperature 0.9 with seed 7 gave {first.text!r}, then {second.text!r}")
        return "temperature 0.9, seed 7 twice: the same text"

    def free_reasoning(self) -> str:
        assert self.constrained.constraint is not None
        constraint = replace(self.constrained.constraint, reasoning=ReasoningPrefix(max_chars=60))
        request = replace(self.constrained, constraint=constraint, sampling=replace(self.constrained.sampling,
                                                                                   max_tokens=128))
        if self.caps.free_reasoning:
            done = self.generate("reasoning", request)
            if done.parsed is None:
                raise _Failed(f"free reasoning then JSON does not validate: {done.validation_error} Text: {done.text!r}")
            if len(done.parsed.reasoning) > 60:
                raise _Failed(f"the reasoning has {len(done.parsed.reasoning)} characters, over max_chars 60")
            return f"reasoning {done.parsed.reasoning!r}, then valid JSON"
        if self.caps.constraint == "none":
            raise _Skipped("capabilities.constraint is 'none': nothing to enforce, the reply is only validated")
        try:
            self.backend.generate(request)
        except ConstraintError as exc:
            return f"refused as capabilities.free_reasoning says: {exc.message}"
        raise _Failed(f"capabilities.free_reasoning is False, yet a {self.caps.constraint!r} request with free "
                      "reasoning did not raise ConstraintError (never loosen a constraint silently)")

    def images(self) -> str:
        """A request with a picture: answered under the constraint where capabilities.images says so, else
        refused with a BackendError (a picture must never be dropped silently)."""
        from nlap_local.backends.errors import BackendError, HttpBackendError

        question = self.constrained.messages[-1]
        request = replace(self.constrained, messages=(*self.constrained.messages[:-1],
                                                      Message(question.role, (ImagePart(_picture()), TextPart(question.text)))))
        if not self.caps.images:
            try:
                self.backend.generate(request)
            except BackendError as exc:
                return f"refused as capabilities.images says: {exc.message}"
            raise _Failed("capabilities.images is False, yet a request with a picture did not raise BackendError "
                          "(never drop a picture silently)")
        try:
            done = self.generate("picture", request)
        except _Failed as failed:
            if isinstance(failed.__cause__, HttpBackendError):
                raise _Skipped(f"the server does not read pictures: {failed.__cause__.message}") from None
            raise
        if done.parsed is None:
            raise _Failed(f"a request with a picture does not validate: {done.validation_error} Text: {done.text!r}")
        return f"a picture and the question: {done.text!r}"

    def counts_and_timings(self) -> str:
        if not self.done:
            raise _Failed("no completion to check: every generation failed")
        for key, c in self.done.items():
            problems = _count_problems(c, self.backend, self.caps)
            if problems:
                raise _Failed(f"{key}: " + "; ".join(problems))
        return f"consistent in all {len(self.done)} completions"

    def token_ids(self) -> str:
        if not self.done:
            raise _Failed("no completion to check: every generation failed")
        for key, c in self.done.items():
            ids = c.token_ids
            if not self.caps.token_ids:
                if ids:
                    raise _Failed(f"{key}: token_ids are returned, but capabilities.token_ids is False")
                continue
            if not len(ids) <= c.completion_tokens <= len(ids) + 1:
                raise _Failed(f"{key}: {len(ids)} token_ids for {c.completion_tokens} completion tokens "
                              "(only an end-of-generation token may be left out)")
            if c.finish_reason == "length" and len(ids) != c.completion_tokens:
                raise _Failed(f"{key}: cut off by length with {c.completion_tokens} tokens but {len(ids)} token_ids")
        if not self.caps.token_ids:
            return "none returned, as capabilities.token_ids says"
        return "completion_tokens match token_ids in every completion"

    def close(self) -> str:
        self.backend.close()
        self.backend.close()
        return "close() twice raised nothing"


def _count_problems(c: Completion, backend: Backend, caps: Capabilities) -> list[str]:
    problems = []
    counts = {"prompt_tokens": c.prompt_tokens, "completion_tokens": c.completion_tokens,
              "prompt_tokens_evaluated": c.prompt_tokens_evaluated, "prompt_tokens_reused": c.prompt_tokens_reused,
              "forced_tokens": c.forced_tokens}
    problems += [f"{k} = {v!r} is not a non-negative int" for k, v in counts.items()
                 if not isinstance(v, int) or isinstance(v, bool) or v < 0]
    if problems:
        return problems
    if c.prompt_tokens == 0:
        problems.append("prompt_tokens is 0 for a non-empty prompt")
    if c.prompt_tokens_reused > c.prompt_tokens:
        problems.append(f"prompt_tokens_reused {c.prompt_tokens_reused} > prompt_tokens {c.prompt_tokens}")
    if c.prompt_tokens_evaluated + c.prompt_tokens_reused != c.prompt_tokens:
        problems.append(f"evaluated {c.prompt_tokens_evaluated} + reused {c.prompt_tokens_reused} != prompt_tokens "
                        f"{c.prompt_tokens}")
    if c.forced_tokens > c.completion_tokens:
        problems.append(f"forced_tokens {c.forced_tokens} > completion_tokens {c.completion_tokens}")
    if c.forced_tokens and not caps.fast_forward:
        problems.append(f"{c.forced_tokens} forced tokens, but capabilities.fast_forward is False")
    for name in ("prefill_seconds", "decode_seconds"):
        value = getattr(c, name)
        if not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
            problems.append(f"{name} = {value!r} is not a finite, non-negative number")
    if (c.backend, c.model) != (backend.name, backend.model_id):
        problems.append(f"the completion says backend {c.backend!r}, model {c.model!r}; the backend is "
                        f"{backend.name!r}, {backend.model_id!r}")
    return problems


def _result(name: str, check: Callable[[], str]) -> CheckResult:
    status: Status
    try:
        status, reason = "pass", check()
    except _Skipped as skip:
        status, reason = "skip", str(skip)
    except _Failed as failure:
        status, reason = "fail", str(failure)
    except Exception as exc:  # a backend that breaks its own surface is a finding, not a crash of the checker
        status, reason = "fail", f"raised {type(exc).__name__}: {exc}"
    return CheckResult(name, status, reason)
