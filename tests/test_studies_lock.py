"""The sweep directory's lock and the checks of an output directory (issue 12: a, c, e)."""

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from ehss_design.design import Design
from ehss_design.errors import InputError
from ehss_design.studies import sweep as sw
from ehss_design.studies.journal import LOCK

ROOT = Path(__file__).resolve().parents[1]

WORKER = textwrap.dedent("""
    import sys, time, pathlib
    from ehss_design.design import Design
    from ehss_design.studies import sweep as sw

    out, flag, go, pause = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2]), pathlib.Path(sys.argv[3]), \\
        float(sys.argv[4])

    def slow(tasks, spec):
        flag.write_text("started")
        deadline = time.monotonic() + 120
        while pause < 0 and not go.exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(max(pause, 0.0))
        return [{"mae": float(t.draw + 1)} for t in tasks]

    spec = sw.SweepSpec.from_design(Design.paper(), uncertainty={"m": "uniform:10%"}, draws=40, chunk_size=1,
                                    margins=False)
    sw.run_sweep(spec, out, evaluate=slow, quiet=True, resume=(out / "sweep.json").exists())
""")


def fast(tasks, spec):
    return [{"mae": float(t.draw + 1)} for t in tasks]


def small_spec():
    return sw.SweepSpec.from_design(Design.paper(), uncertainty={"m": "uniform:10%"}, draws=40, chunk_size=1,
                                    margins=False)


def start_worker(tmp_path, out, pause=-1.0):
    script = tmp_path / "worker.py"
    script.write_text(WORKER)
    flag, go = tmp_path / "started", tmp_path / "go"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    with open(tmp_path / "worker.err", "wb") as err:
        process = subprocess.Popen([sys.executable, str(script), str(out), str(flag), str(go), str(pause)],
                                   cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=err)
    deadline = time.monotonic() + 120
    while not flag.exists():
        if process.poll() is not None:
            raise AssertionError((tmp_path / "worker.err").read_text())
        assert time.monotonic() < deadline, "the worker did not start"
        time.sleep(0.02)
    return process, go


def dead_pid() -> int:
    process = subprocess.Popen([sys.executable, "-c", "pass"])
    process.wait()
    return process.pid


def write_lock(directory: Path, **owner):
    directory.mkdir(parents=True, exist_ok=True)
    record = {"pid": dead_pid(), "host": socket.gethostname(), "started": "2020-01-01T00:00:00+0000",
              "token": "feedfacefeedface"}
    record.update(owner)
    (directory / LOCK).write_text(json.dumps(record))


# ----------------------------------------------------------------------------- the lock

@pytest.mark.slow
def test_a_second_sweep_on_a_folder_in_use_refuses(tmp_path):
    out = tmp_path / "s"
    process, go = start_worker(tmp_path, out)
    try:
        owner = json.loads((out / LOCK).read_text())
        assert owner["pid"] == process.pid and owner["host"] == socket.gethostname() and owner["started"]
        for kw in (dict(), dict(resume=True), dict(overwrite=True)):
            with pytest.raises(InputError, match=rf"in use by another sweep \(process {process.pid} on "):
                sw.run_sweep(small_spec(), out, evaluate=fast, quiet=True, **kw)
        assert json.loads((out / LOCK).read_text())["pid"] == process.pid   # the refusal left the lock alone
    finally:
        go.write_text("go")
        process.wait(timeout=120)
    assert process.returncode == 0, (tmp_path / "worker.err").read_text()
    assert not (out / LOCK).exists()
    done = sw.run_sweep(small_spec(), out, evaluate=fast, quiet=True, resume=True)
    assert done.complete and len(done.rows) == 40


def test_the_same_process_cannot_take_a_held_directory_twice(tmp_path):
    with sw.SweepLock(tmp_path / "s") as lock:
        assert lock.read()["pid"] == os.getpid()
        with pytest.raises(InputError, match="in use by another sweep"):
            sw.SweepLock(tmp_path / "s").acquire()
        with pytest.raises(InputError, match="in use by another sweep"):
            sw.run_sweep(small_spec(), tmp_path / "s", evaluate=fast, quiet=True)
    assert not (tmp_path / "s" / LOCK).exists()
    sw.SweepLock(tmp_path / "s").acquire().release()


def test_a_stale_lock_of_a_dead_process_is_taken_over(tmp_path):
    out = tmp_path / "s"
    write_lock(out)
    result = sw.run_sweep(small_spec(), out, evaluate=fast, quiet=True)
    assert result.complete and not (out / LOCK).exists()
    if os.path.isdir("/proc/self"):
        # a pid that is alive again but is another process (other start time) is stale too
        write_lock(out, pid=os.getppid(), process_start=-1)
        assert sw.run_sweep(small_spec(), out, evaluate=fast, quiet=True, resume=True).complete


def test_a_lock_naming_a_live_process_or_another_host_is_respected(tmp_path):
    out = tmp_path / "s"
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        write_lock(out, pid=sleeper.pid)
        with pytest.raises(InputError, match=rf"process {sleeper.pid} on {socket.gethostname()}"):
            sw.run_sweep(small_spec(), out, evaluate=fast, quiet=True)
    finally:
        sleeper.kill()
        sleeper.wait()
    assert sw.run_sweep(small_spec(), out, evaluate=fast, quiet=True).complete   # now stale: taken over
    write_lock(out, host="another-host.invalid", pid=1)
    with pytest.raises(InputError, match="another-host.invalid"):
        sw.run_sweep(small_spec(), out, evaluate=fast, quiet=True, resume=True)


@pytest.mark.slow
def test_a_killed_sweep_leaves_a_stale_lock_and_resumes_exactly(tmp_path):
    out = tmp_path / "s"
    process, _ = start_worker(tmp_path, out, pause=0.05)
    deadline = time.monotonic() + 120
    while (out / "runs.jsonl").read_text().count("\n") < 5:
        assert time.monotonic() < deadline and process.poll() is None
        time.sleep(0.01)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert json.loads((out / LOCK).read_text())["pid"] == process.pid
    kept = sw.load_sweep(out)
    assert 5 <= len(kept.rows) < 40 and not kept.complete
    resumed = sw.run_sweep(small_spec(), out, evaluate=fast, quiet=True, resume=True)
    reference = sw.run_sweep(small_spec(), evaluate=fast, quiet=True)
    assert resumed.complete and resumed.rows == reference.rows
    assert not (out / LOCK).exists()


def test_resume_with_overwrite_is_refused_before_anything(tmp_path):
    with pytest.raises(InputError, match="resume.*cannot be combined with overwrite"):
        sw.run_sweep(small_spec(), tmp_path / "s", resume=True, overwrite=True, quiet=True)
    assert not (tmp_path / "s").exists()


# ----------------------------------------------------------------------------- output directories

def test_an_output_path_that_is_a_file_or_below_one_is_refused(tmp_path):
    path = tmp_path / "file.txt"
    path.write_text("x")
    with pytest.raises(InputError, match="is a file"):
        sw.check_output_directory(path)
    with pytest.raises(InputError, match="lies below"):
        sw.check_output_directory(path / "sub" / "dir")
    calls = []
    with pytest.raises(InputError, match="is a file"):
        sw.run_sweep(small_spec(), path, evaluate=lambda t, s: calls.append(1), quiet=True)
    assert calls == [] and path.read_text() == "x"
    assert sw.check_output_directory(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()                 # checking creates nothing


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs /proc")
def test_an_unwritable_output_directory_is_refused():
    with pytest.raises(InputError, match="not writable"):
        sw.check_output_directory("/proc/ehss-sweep-output")


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root writes anywhere")
def test_a_read_only_directory_is_refused(tmp_path):
    locked = tmp_path / "ro"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(InputError, match="not writable"):
            sw.check_output_directory(locked / "out")
    finally:
        locked.chmod(0o700)


def test_without_flock_the_owner_record_alone_decides(tmp_path, monkeypatch):
    monkeypatch.setattr(sw.SweepLock, "_flock", lambda self: None)      # e.g. a file system without flock
    out = tmp_path / "s"
    write_lock(out)                                                        # a dead process: taken over
    with sw.SweepLock(out) as lock:
        assert lock.read()["pid"] == os.getpid()
        with pytest.raises(InputError, match=f"process {os.getpid()} on"):
            sw.SweepLock(out).acquire()                                    # held by this process
    assert not (out / LOCK).exists()
    write_lock(out, pid=os.getppid())                                      # a live process of this host
    with pytest.raises(InputError, match=f"process {os.getppid()} on"):
        sw.SweepLock(out).acquire()
