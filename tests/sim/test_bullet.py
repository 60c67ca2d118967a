"""PyBullet's build-time banner never reaches the user: importing the simulator and running a command are quiet."""

from __future__ import annotations

import os
import pty
import re
import select
import subprocess
import sys

ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")
BAR_LINE = re.compile(r"oracle(?: [a-z_]+ L[1-4])? [━╸╺ ]+ \d+/\d+ \d+:\d{2}:\d{2}")


def run_python(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)


def test_plain_pybullet_prints_the_banner_so_the_guard_is_needed() -> None:
    assert "pybullet build time" in run_python("import pybullet").stderr


def test_importing_the_simulator_prints_nothing() -> None:
    out = run_python("import nlap_local.sim.world, nlap_local.sim.effectors; print('ok')")
    assert out.stdout == "ok\n" and out.stderr == ""


def test_the_oracle_command_writes_only_its_progress_bar_to_a_terminal() -> None:
    """stderr is a real pseudo-terminal, as for a user, so the progress bar draws and the banner would show."""
    master, slave = pty.openpty()
    env = {**os.environ, "TERM": "xterm", "COLUMNS": "120"}
    proc = subprocess.Popen([sys.executable, "-m", "nlap_local", "oracle", "--tasks", "rotate", "--episodes", "1"],
                            stdout=subprocess.PIPE, stderr=slave, env=env)
    os.close(slave)
    chunks = []
    while True:
        ready, _, _ = select.select([master], [], [], 120)
        if not ready:
            proc.kill()
            raise AssertionError("no output from the oracle command within 120 s")
        try:
            data = os.read(master, 4096)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    stdout = proc.stdout.read().decode() if proc.stdout else ""
    assert proc.wait(timeout=60) == 0
    assert "rotate" in stdout and "100.0%" in stdout
    stderr = ANSI.sub("", b"".join(chunks).decode(errors="replace"))
    assert "pybullet" not in stderr
    lines = [line.strip() for line in re.split(r"[\r\n]+", stderr) if line.strip()]
    assert lines, "the progress bar should draw on a terminal"
    assert all(BAR_LINE.fullmatch(line) for line in lines), lines
