"""A full disk or an unwritable NLAP_HOME under a real `nlap eval`: a clear stop, intact records, a clean resume."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from collections.abc import Callable
from pathlib import Path

import pytest

from nlap_local.eval.store import RecordStore, cell_key

EPISODES = 10  # records of about 1.7 kB each
SWEEP = ["eval", "--tasks", "rotate", "--episodes", str(EPISODES), "--model", "perfect-text", "--workers", "1",
         "--no-transcripts", "--no-report", "--quiet"]
NO_MOUNT = "test_an_injected_full_disk_mid_sweep_stops_cleanly_and_resumes asserts the same guarantee everywhere"
NO_READ_ONLY = ("test_an_injected_read_only_nlap_home_stops_the_sweep_and_says_what_to_change asserts the same "
                "guarantee everywhere")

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

# The sweep with the record store's `os` replaced by a disk that has `room` bytes left: in "short write" mode
# write() takes what fits and then fails with ENOSPC (what a nearly full local disk does); in "fsync" mode every
# write is taken and the fsync after the one that overflowed fails (delayed allocation, NFS, thin volumes).
# Needs no privileges, mounts or particular file system.
INJECTED_FULL_DISK = textwrap.dedent("""
    import errno, os, sys
    from nlap_local.eval import store
    room, mode = int(sys.argv[1]), sys.argv[2]

    def no_space():
        return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    class NearlyFullDisk:
        overflowed = False

        def __getattr__(self, name):
            return getattr(os, name)

        def write(self, fd, data):
            global room
            if mode == "short write":
                if room <= 0:
                    raise no_space()
                data = data[:room]
            elif len(data) > room:
                self.overflowed = True
            room -= len(data)
            return os.write(fd, data)

        def fsync(self, fd):
            if self.overflowed:
                raise no_space()
            os.fsync(fd)

    store.os = NearlyFullDisk()
    from nlap_local.cli import main
    main(sys.argv[3:])
""")

# The command with $NLAP_HOME behaving as an empty folder nobody may write into (what chmod 0o500 gives a user
# that is not root): creating anything directly in it fails with EACCES, whatever the process's privileges.
INJECTED_READ_ONLY_HOME = textwrap.dedent("""
    import builtins, errno, io, os, sys
    home = os.path.realpath(os.environ["NLAP_HOME"])
    real = {name: getattr(os, name) for name in ("mkdir", "open", "replace", "rename", "link", "symlink")}
    real_open = builtins.open

    def refused(path):
        if isinstance(path, int):
            return False
        # deeper paths need a folder in home first, whose creation fails here; the real call says ENOENT
        return os.path.dirname(os.path.realpath(os.fsdecode(path))) == home

    def deny(path):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), os.fsdecode(path))

    def guard(name, *paths):
        def call(*args, **kwargs):
            for index in paths:
                if refused(args[index]):
                    deny(args[index])
            return real[name](*args, **kwargs)
        return call

    def guarded_os_open(path, flags, *args, **kwargs):
        if flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_APPEND | os.O_TRUNC) and refused(path):
            deny(path)
        return real["open"](path, flags, *args, **kwargs)

    def guarded_open(file, mode="r", *args, **kwargs):
        if any(c in mode for c in "wax+") and refused(file):
            deny(file)
        return real_open(file, mode, *args, **kwargs)

    os.mkdir = guard("mkdir", 0)
    os.replace, os.rename, os.link, os.symlink = (guard(n, 1) for n in ("replace", "rename", "link", "symlink"))
    os.open = guarded_os_open
    builtins.open = io.open = guarded_open
    from nlap_local.cli import main
    main(sys.argv[1:])
""")


def nlap(*args: str, env: dict[str, str] | None = None, prefix: tuple[str, ...] = ("-m", "nlap_local"),
         wrapper: tuple[str, ...] = ()) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*wrapper, sys.executable, *prefix, *args], capture_output=True, text=True,
                          env={**os.environ, "NLAP_DEBUG": "", **(env or {})}, timeout=180, check=False)


@pytest.fixture(scope="module")
def warm_lines(tmp_path_factory: pytest.TempPathFactory) -> list[bytes]:
    """The sweep's records from a run with no limit: it fills the simulator's cache (so the limited runs write
    nothing but records) and shows how long the records are."""
    warm = tmp_path_factory.mktemp("warm")
    done = nlap(*SWEEP, "--out", str(warm))
    assert done.returncode == 0, done.stderr
    return (warm / "records.jsonl").read_bytes().splitlines(keepends=True)


def three_and_a_half(lines: list[bytes]) -> int:
    """Bytes that hold three records and half of the fourth."""
    return sum(len(line) for line in lines[:3]) + len(lines[3]) // 2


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


def test_a_file_size_limit_mid_sweep_stops_cleanly_and_resumes(tmp_path: Path, warm_lines: list[bytes]) -> None:
    run = tmp_path / "run"
    records = run / "records.jsonl"
    done = nlap(str(three_and_a_half(warm_lines)), *SWEEP, "--out", str(run), prefix=("-c", LIMITED))
    kept = check_stopped_cleanly(done, records, "File too large")
    assert kept.count(b"\n") == 3
    check_resumed(nlap(*SWEEP, "--out", str(run)), records, kept)


@pytest.mark.parametrize("mode", ["short write", "fsync"])
def test_an_injected_full_disk_mid_sweep_stops_cleanly_and_resumes(tmp_path: Path, warm_lines: list[bytes],
                                                                   mode: str) -> None:
    run = tmp_path / "run"
    records = run / "records.jsonl"
    done = nlap(str(three_and_a_half(warm_lines)), mode, *SWEEP, "--out", str(run), prefix=("-c", INJECTED_FULL_DISK))
    kept = check_stopped_cleanly(done, records, "No space left on device")
    assert kept.count(b"\n") == 3
    check_resumed(nlap(*SWEEP, "--out", str(run)), records, kept)


def why_not(script: str) -> str | None:
    """None if `script` runs in a private mount namespace here, else why it cannot."""
    if shutil.which("unshare") is None:
        return "unshare (util-linux) is not installed"
    probe = subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True, text=True, timeout=60,
                           check=False)
    return None if probe.returncode == 0 else (probe.stderr.strip() or f"exit status {probe.returncode}")


def tmpfs_disk(tmp_path: Path, disk: Path) -> tuple[str, str, str]:
    """Shell commands that mount, fill and make room on the disk."""
    # 12 KiB: sweep.json and .lock (the writer's pid) take a page each, so the records get one (three fit) and
    # run out of space mid-sweep
    return f"mount -t tmpfs -o size=12k tmpfs {disk}", "true", f"mount -o remount,size=1m {disk}"


def ext4_loop_disk(tmp_path: Path, disk: Path) -> tuple[str, str, str]:
    """Shell commands that mount, fill and make room on the disk."""
    missing = [tool for tool in ("mkfs.ext4", "fallocate") if shutil.which(tool) is None]
    if missing:
        pytest.skip(f"cannot make an ext4 image: {', '.join(missing)} not installed; {NO_MOUNT}")
    image = tmp_path / "disk.img"
    with image.open("wb") as handle:
        handle.truncate(4 << 20)
    subprocess.run(["mkfs.ext4", "-q", "-F", "-m", "0", "-b", "1024", str(image)], check=True, timeout=60,
                   capture_output=True)
    # a filler file takes all but 12 KiB: sweep.json and the folders take a few blocks, then some records
    # fit; deleting the filler makes room for the rest
    fill = f"fallocate -l $(( $(stat -f -c '%a * %S' {disk}) - 12288 )) {disk}/filler"
    return f"mount -o loop {image} {disk}", fill, f"rm {disk}/filler"


@pytest.mark.parametrize("label, make_disk", [("a tmpfs", tmpfs_disk), ("ext4 on a loop device", ext4_loop_disk)],
                         ids=["tmpfs", "ext4-loop"])
def test_a_really_full_disk_mid_sweep_stops_cleanly_and_resumes(
        tmp_path: Path, warm_lines: list[bytes], label: str,
        make_disk: Callable[[Path, Path], tuple[str, str, str]]) -> None:
    disk = tmp_path / "disk"
    disk.mkdir()
    mount, fill, make_room = make_disk(tmp_path, disk)
    reason = why_not(f"{mount} && umount {disk}")
    if reason:
        pytest.skip(f"cannot mount {label} in a private mount namespace here ({reason}); {NO_MOUNT}")
    run, out = disk / "run", tmp_path / "out"
    out.mkdir()
    nlap_cmd = f"{sys.executable} -m nlap_local {' '.join(SWEEP)} --out {run}"
    # the disk fills mid-sweep; then the same namespace makes room and resumes. The disk vanishes with the
    # namespace, so copy out.
    script = textwrap.dedent(f"""
        {mount} && {fill} || exit 99
        {nlap_cmd} 2> {out}/first.err; echo $? > {out}/first.rc
        cp {run}/records.jsonl {out}/after-full.jsonl
        {make_room}
        {nlap_cmd} 2> {out}/second.err; echo $? > {out}/second.rc
        cp {run}/records.jsonl {out}/final.jsonl
        umount {disk}
    """)
    subprocess.run(["unshare", "-m", "sh", "-c", script], check=True, timeout=300)

    def outcome(name: str) -> subprocess.CompletedProcess[str]:
        rc, err = (out / f"{name}.rc").read_text(), (out / f"{name}.err").read_text()
        return subprocess.CompletedProcess([], int(rc), "", err)

    kept = check_stopped_cleanly(outcome("first"), run / "records.jsonl", "No space left on device",
                                 on_disk=out / "after-full.jsonl")
    check_resumed(outcome("second"), out / "final.jsonl", kept)


HOME_SWEEP = ["eval", "--tasks", "rotate", "--episodes", "1", "--model", "oracle", "--workers", "1", "--no-report",
              "--quiet"]
MODEL = "smollm2-135m-instruct-q4_1"
DROP_DAC = ("setpriv", "--bounding-set", "-dac_override,-dac_read_search")


def root_meets_permissions(tmp_path: Path, home: Path) -> bool:
    """Whether root, run through DROP_DAC, is refused a write into a read-only folder as any user is."""
    if shutil.which("setpriv") is None:
        return False
    probe = f"mkdir {tmp_path / 'writable'} && ! mkdir {home / 'probe'} 2>/dev/null"
    return subprocess.run([*DROP_DAC, "sh", "-c", probe], capture_output=True, timeout=60, check=False).returncode == 0


def check_refused_home(done: subprocess.CompletedProcess[str], home: Path, run: Path, why: str) -> None:
    assert done.returncode == 1, done.stderr
    assert "Traceback" not in done.stderr and "internal error" not in done.stderr
    errors = [line for line in done.stderr.splitlines() if line.startswith("error: ")]
    assert len(errors) == 1, done.stderr
    assert f"into the cache folder {home} (NLAP_HOME): {why}" in errors[0]
    assert "Set NLAP_HOME to a folder you can write to" in errors[0]
    assert run.is_dir() and not (run / "records.jsonl").exists()


def check_home_resumed(done: subprocess.CompletedProcess[str], run: Path) -> None:
    assert done.returncode == 0, done.stderr
    assert len(RecordStore(run / "records.jsonl").load().records) == 1


def test_an_injected_read_only_nlap_home_stops_the_sweep_and_says_what_to_change(tmp_path: Path) -> None:
    home, run = tmp_path / "home", tmp_path / "run"
    home.mkdir()
    env = {"NLAP_HOME": str(home)}
    done = nlap(*HOME_SWEEP, "--out", str(run), env=env, prefix=("-c", INJECTED_READ_ONLY_HOME))
    check_refused_home(done, home, run, "Permission denied")
    assert list(home.iterdir()) == []
    pulled = nlap("models", "pull", MODEL, env=env, prefix=("-c", INJECTED_READ_ONLY_HOME))
    assert pulled.returncode == 1, pulled.stderr
    assert f"Cannot write model '{MODEL}' into the cache folder {home} (NLAP_HOME): Permission denied" in pulled.stderr
    check_home_resumed(nlap(*HOME_SWEEP, "--out", str(run), env=env), run)


def test_a_read_only_nlap_home_folder_stops_the_sweep_and_says_what_to_change(tmp_path: Path) -> None:
    home, run = tmp_path / "home", tmp_path / "run"
    home.mkdir()
    home.chmod(0o500)
    wrapper: tuple[str, ...] = ()
    if os.geteuid() == 0:  # root writes through permissions unless it gives up CAP_DAC_OVERRIDE
        if not root_meets_permissions(tmp_path, home):
            pytest.skip("running as root, and setpriv is missing or cannot drop CAP_DAC_OVERRIDE here, so a "
                        f"read-only folder is still writable; {NO_READ_ONLY}")
        wrapper = DROP_DAC
    env = {"NLAP_HOME": str(home)}
    try:
        check_refused_home(nlap(*HOME_SWEEP, "--out", str(run), env=env, wrapper=wrapper), home, run,
                           "Permission denied")
        assert list(home.iterdir()) == []
    finally:
        home.chmod(0o700)
    check_home_resumed(nlap(*HOME_SWEEP, "--out", str(run), env=env, wrapper=wrapper), run)


def test_a_read_only_mounted_nlap_home_stops_the_sweep_and_says_what_to_change(tmp_path: Path) -> None:
    home, run, out = tmp_path / "home", tmp_path / "run", tmp_path / "out"
    home.mkdir()
    out.mkdir()
    read_only = f"mount --bind {home} {home} && mount -o remount,bind,ro {home}"
    reason = why_not(f"{read_only} && umount {home}")
    if reason:
        pytest.skip(f"cannot bind-mount a folder read-only in a private mount namespace here ({reason}); "
                    f"{NO_READ_ONLY}")
    command = f"NLAP_HOME={home} NLAP_DEBUG= {sys.executable} -m nlap_local {' '.join(HOME_SWEEP)} --out {run}"
    script = f"{read_only} || exit 99\n{command} 2> {out}/err; echo $? > {out}/rc\n"
    subprocess.run(["unshare", "-m", "sh", "-c", script], check=True, timeout=300)
    done = subprocess.CompletedProcess([], int((out / "rc").read_text()), "", (out / "err").read_text())
    check_refused_home(done, home, run, "Read-only file system")
    assert list(home.iterdir()) == []
    check_home_resumed(nlap(*HOME_SWEEP, "--out", str(run), env={"NLAP_HOME": str(home)}), run)
