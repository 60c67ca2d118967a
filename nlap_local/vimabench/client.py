"""The kit's side of the worker: start it in the original's environment, send requests, read answers."""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
from pathlib import Path
from types import TracebackType
from typing import Any

from nlap_local.core.errors import NlapError
from nlap_local.core.paths import REPO_DIR

WORKER = Path(__file__).with_name("worker.py")
PYTHON_ENV = "NLAP_VIMABENCH_PYTHON"  # the original's Python, where it is not the checkout's .venv-vimabench
INSTALL = "make vimabench"  # builds .venv-vimabench from ../shared/vendor/VIMABench (VIMABENCH=PATH for another)


class VimaBenchError(NlapError):
    """The original VIMA-Bench could not be reached, or refused a request."""


def vimabench_python() -> Path:
    """The Python of the original's environment: $NLAP_VIMABENCH_PYTHON, else the checkout's .venv-vimabench."""
    given = os.environ.get(PYTHON_ENV)
    python = Path(given) if given else REPO_DIR / ".venv-vimabench" / "bin" / "python"
    if not python.is_file():
        raise VimaBenchError(f"The original VIMA-Bench's environment is not installed ({python} does not exist).",
                             hint=f"Run `{INSTALL}` in the checkout, or set {PYTHON_ENV} to its Python.")
    return python


class Worker:
    """One worker process serving requests in order; a context manager that stops it."""

    def __init__(self, python: Path | None = None) -> None:
        self._log = tempfile.TemporaryFile(mode="w+")  # noqa: SIM115  closed by close(); quoted when it dies
        self._process = subprocess.Popen([str(python or vimabench_python()), str(WORKER)], stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE, stderr=self._log, text=True, bufsize=1)
        hello = self._read()
        self.numpy = hello.get("numpy")
        self.source: str = hello.get("source", "")  # sha256 of the original's sources this worker runs

    @property
    def alive(self) -> bool:
        return self._process.poll() is None

    def call(self, op: str, **args: Any) -> Any:
        """The worker's answer to `op(**args)`; a request it refuses raises VimaBenchError with its reason."""
        assert self._process.stdin is not None
        try:
            self._process.stdin.write(json.dumps({"op": op, "args": args}) + "\n")
            self._process.stdin.flush()
        except BrokenPipeError:
            raise self._died() from None
        reply = self._read()
        if "error" in reply:
            raise VimaBenchError(f"The original VIMA-Bench refused {op}({_shown(args)}): {reply['error']}")
        return reply["ok"]

    def _read(self) -> dict[str, Any]:
        assert self._process.stdout is not None
        line = self._process.stdout.readline()
        if not line:
            raise self._died()
        answer: dict[str, Any] = json.loads(line)
        return answer

    def _died(self) -> VimaBenchError:
        code = self._process.wait(timeout=30)
        self._log.seek(0)
        tail = self._log.read()[-1500:].strip()
        return VimaBenchError(f"The original VIMA-Bench's worker exited (code {code}); its last words:\n{tail}",
                              hint=f"Check its environment (`{INSTALL}`).")

    def close(self) -> None:
        if self._process.poll() is None:
            assert self._process.stdin is not None
            self._process.stdin.close()
            try:
                self._process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
        self._log.close()

    def __enter__(self) -> Worker:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def _shown(args: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in args.items())
