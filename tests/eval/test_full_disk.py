"""A disk that fills up while a real `nlap eval` writes records: the sweep stops with a message, the records
already written are intact, and the same command resumes once there is space."""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from nlap_local.eval.store import RecordStore, cell_key

EPISODES = 10  # records of about 1.3 kB each
SWEEP = ["eval", "--tasks", "rotate", "--episodes", str(EPISODES), "--model", "perfect-text", "--workers", "1",
         "--no-transcripts", "--no-report", "--quiet"]

# The sweep under a file size limit (RLIMIT_FSIZE): past it the kernel refuses writes (EFBIG) exactly as a
# full disk refuses them (ENOSPC), in any process and without privileges.
LIMITED = textwrap.dedent("""
    import resource, signal, sys
    limit = int(sys.argv[1])
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # get the error from write() instead of being killed
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    from nlap_local.cli import main
    main(sys.argv[2:])
""")


def nlap(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "nlap_local", *args], capture_output=True, text=True, timeout=180,
                          check=False)


def check_stopped_cleanly(done: subprocess.CompletedProcess[str], records: Path, why: str,
                          on_disk: Path | None = None) -> bytes:
    """The sweep stopped with one clear message and left only whole records; returns the file's bytes
    (read from `on_disk`, a copy, when the file itself is gone)."""
    assert done.returncode == 1, done.stderr
    assert "Traceback" not in done.stderr and f"Writing a record to {records} failed: {why}" in done.stderr
    assert "The records already written are intact" in done.stderr and "run the same command again" in done.stderr
    on_disk = on_disk or records
    kept = on_disk.read_bytes()
    loaded = RecordStore(on_disk).load(repair=False)
    assert loaded.torn_tail_bytes == 0 and kept.endswith(b"\n")  # the refused record was cut back off at once
    assert 1 <= len(loaded.records) < EPISODES
    return kept


def check_resumed(done: subprocess.CompletedProcess[str], records: Path, kept: bytes) -> None:
    assert done.returncode == 0, done.stderr
    final = RecordStore(records).load()
    assert len(final.records) == EPISODES == len({cell_key(r) for r in final.records})
    assert final.duplicates == 0 and records.read_bytes().startswith(kept)


def test_a_file_size_limit_mid_sweep_stops_cleanly_and_resumes(tmp_path: Path) -> None:
    # a first run (no limit) fills the simulator's cache and shows how long the records are
    warm = tmp_path / "warm"
    assert nlap(*SWEEP, "--out", str(warm)).returncode == 0
    lines = (warm / "records.jsonl").read_bytes().splitlines(keepends=True)
    limit = sum(len(line) for line in lines[:3]) + len(lines[3]) // 2  # three records fit, the fourth does not
    run = tmp_path / "run"
    records = run / "records.jsonl"
    done = subprocess.run([sys.executable, "-c", LIMITED, str(limit), *SWEEP, "--out", str(run)],
                          capture_output=True, text=True, timeout=180, check=False)
    kept = check_stopped_cleanly(done, records, "File too large")
    assert kept.count(b"\n") == 3
    check_resumed(nlap(*SWEEP, "--out", str(run)), records, kept)


def can_mount_tmpfs(where: Path) -> bool:
    if shutil.which("unshare") is None:
        return False
    probe = subprocess.run(["unshare", "-m", "sh", "-c", f"mount -t tmpfs -o size=64k tmpfs {where}"],
                           capture_output=True, check=False)
    return probe.returncode == 0


def test_a_really_full_disk_mid_sweep_stops_cleanly_and_resumes(tmp_path: Path) -> None:
    disk = tmp_path / "disk"
    disk.mkdir()
    if not can_mount_tmpfs(disk):
        pytest.skip("needs a private mount namespace to mount a tiny tmpfs (root or user namespaces)")
    assert nlap(*SWEEP, "--out", str(tmp_path / "warm")).returncode == 0  # the sim cache lives elsewhere
    run, out = disk / "run", tmp_path / "out"
    out.mkdir()
    nlap_cmd = f"{sys.executable} -m nlap_local {' '.join(SWEEP)} --out {run}"
    # 8 KiB: sweep.json takes a page, so the records get one (three fit) and run out of space mid-sweep;
    # then the same namespace grows the disk and resumes. The tmpfs vanishes with it, so copy out.
    script = textwrap.dedent(f"""
        mount -t tmpfs -o size=8k tmpfs {disk} || exit 99
        {nlap_cmd} 2> {out}/first.err; echo $? > {out}/first.rc
        cp {run}/records.jsonl {out}/after-full.jsonl
        mount -o remount,size=1m {disk}
        {nlap_cmd} 2> {out}/second.err; echo $? > {out}/second.rc
        cp {run}/records.jsonl {out}/final.jsonl
    """)
    subprocess.run(["unshare", "-m", "sh", "-c", script], check=True, timeout=300)

    def outcome(name: str) -> subprocess.CompletedProcess[str]:
        rc, err = (out / f"{name}.rc").read_text(), (out / f"{name}.err").read_text()
        return subprocess.CompletedProcess([], int(rc), "", err)

    kept = check_stopped_cleanly(outcome("first"), run / "records.jsonl", "No space left on device",
                                 on_disk=out / "after-full.jsonl")
    check_resumed(outcome("second"), out / "final.jsonl", kept)
