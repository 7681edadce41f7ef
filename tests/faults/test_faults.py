"""Real faults (issue #16 item 4): a full disk (a small tmpfs), SIGKILL in the middle of a
checkpoint write, an unwritable folder (a read-only mount), a folder holding another case's
run, the file-size limit (ulimit -f), and signals the program did not handle before.
Each leaves the run folder in a state that either resumes or says why it cannot.

Run by ctest as root (CI): mounting needs root; without it those tests are skipped, unless
RBC_REQUIRE_FAULTS=1 (CI sets it), which turns a skip into a failure.
"""
import filecmp
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

RBCFLOW = os.environ["RBCFLOW"]
CASES = Path(os.environ["RBCFLOW_CASES_DIR"])
ENV = dict(os.environ, OMP_NUM_THREADS="1")

# The CI stenosis case (a cell, 4272 particles), short, writing fields often.
ARGS = ["--set", "time.end=0.02 ms", "--set", "time.field_interval=0.002 ms",
        "--set", "output.checkpoint_interval=0.004 ms", "--set", 'output.shape_times=["0.01 ms"]',
        "--set", "output.profile_time=0.02 ms", "--set", "output.fields=true", "--quiet", "--no-plots"]


def run(out, *extra, check=None, **kw):
    p = subprocess.run([RBCFLOW, "run", str(CASES / "compare_ci.toml"), *ARGS, "--out", str(out), *extra],
                       capture_output=True, text=True, env=ENV, **kw)
    if check is not None:
        assert p.returncode == check, p.stdout + p.stderr
    return p


def resume(out):
    return subprocess.run([RBCFLOW, "run", "--resume", str(out), "--quiet", "--no-plots"], capture_output=True,
                          text=True, env=ENV)


def need_root(what):
    if os.geteuid() != 0:
        if os.environ.get("RBC_REQUIRE_FAULTS") == "1":
            pytest.fail(f"{what} needs root (mount), and RBC_REQUIRE_FAULTS=1")
        pytest.skip(f"{what} needs root (mount)")


class Tmpfs:
    """A real small file system: mount -t tmpfs -o size=... (root only)."""

    def __init__(self, path, size, readonly=False):
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)
        opts = f"size={size}" + (",ro" if readonly else "")
        subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(self.path)], check=True)

    def resize(self, size):
        subprocess.run(["mount", "-o", f"remount,size={size}", str(self.path)], check=True)

    def close(self):
        subprocess.run(["umount", str(self.path)], check=False)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The same run, uninterrupted, on a normal disk."""
    out = tmp_path_factory.mktemp("ref") / "run"
    run(out, check=0)
    return out


def same_run(a, b):
    for f in ("timeseries.csv", "shapes.csv"):
        assert filecmp.cmp(a / f, b / f, shallow=False), f"{f} differs"


def h5_complete(folder):
    """Every HDF5 file opens and reads in full; no temporary is left under a final name."""
    import h5py
    files = sorted(folder.glob("*.h5"))
    for f in files:
        with h5py.File(f, "r") as h:
            for k in h:
                if isinstance(h[k], h5py.Dataset):
                    h[k][()]
    return files


def test_a_full_disk_stops_the_run_with_a_message_and_it_resumes_once_space_is_back(tmp_path, reference):
    need_root("a full disk")
    fs = Tmpfs(tmp_path / "small", "5m")
    try:
        out = fs.path / "run"
        p = run(out)
        print(p.stderr)
        assert p.returncode == 1, p.stdout + p.stderr
        assert "no space left on its file system" in p.stderr
        assert f"rbcflow run --resume {out}" in p.stderr
        assert not (out / "summary.json").exists()
        files = h5_complete(out)
        assert out / "checkpoint.h5" in files and not list(out.glob("*.tmp"))
        fs.resize("64m")  # space is back
        r = resume(out)
        assert r.returncode == 0, r.stderr
        same_run(out, reference)
    finally:
        fs.close()


def test_sigkill_during_a_checkpoint_write_leaves_the_previous_checkpoint_to_resume(tmp_path, reference):
    # A checkpoint every 0.4 us; the process is killed the moment a checkpoint's temporary
    # file appears (mid-write), a few times, until one kill lands inside a write.
    out = tmp_path / "run"
    extra = ["--set", "output.checkpoint_interval=0.0004 ms"]
    for attempt in range(10):
        proc = subprocess.Popen([RBCFLOW, "run", str(CASES / "compare_ci.toml"), *ARGS, "--out", str(out), *extra,
                                 *(["--force"] if attempt else [])], env=ENV, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        tmp = out / "checkpoint.h5.tmp"
        seen_checkpoint = False
        while proc.poll() is None:
            if (out / "checkpoint.h5").exists():
                seen_checkpoint = True
            if seen_checkpoint and tmp.exists():
                os.kill(proc.pid, signal.SIGKILL)
                break
        proc.wait()
        if proc.returncode == -signal.SIGKILL:
            break
    assert proc.returncode == -signal.SIGKILL, "no kill landed inside a checkpoint write in 10 runs"
    print(f"killed in a checkpoint write on attempt {attempt + 1}")
    h5_complete(out)  # the previous checkpoint and every snapshot under its final name are complete
    r = resume(out)
    assert r.returncode == 0, r.stderr
    same_run(out, reference)


def test_an_unwritable_folder_is_refused_before_anything_is_computed(tmp_path):
    need_root("a read-only file system")
    fs = Tmpfs(tmp_path / "ro", "1m", readonly=True)
    try:
        t0 = time.monotonic()
        p = run(fs.path)
        assert p.returncode == 2 and "cannot be written (Read-only file system); nothing was run" in p.stderr
        p = run(fs.path / "sub")
        assert p.returncode == 2 and f"cannot be created in {fs.path} (Read-only file system)" in p.stderr
        assert not (fs.path / "sub").exists()
        assert time.monotonic() - t0 < 10  # refused at once, not after setting up
    finally:
        fs.close()


def test_a_folder_holding_another_cases_run_is_not_overwritten_without_force(tmp_path):
    out = tmp_path / "run"
    run(out, check=0)
    before = {f.name: f.read_bytes() for f in out.iterdir() if f.is_file()}
    p = run(out, "--set", "membrane.kb=5e-9 J/m")
    assert p.returncode == 2 and "holds a run of another case" in p.stderr and "--force" in p.stderr
    assert {f.name: f.read_bytes() for f in out.iterdir() if f.is_file()} == before  # nothing touched
    run(out, "--set", "membrane.kb=5e-9 J/m", "--force", check=0)
    assert "kb = \"5e-9 J/m\"" in (out / "case.used.toml").read_text()


def test_the_file_size_limit_ends_the_run_with_a_message_not_a_silent_kill(tmp_path):
    out = tmp_path / "run"
    cmd = " ".join([RBCFLOW, "run", str(CASES / "compare_ci.toml"), *[f"'{a}'" for a in ARGS], "--out", str(out)])
    p = subprocess.run(["bash", "-c", f"ulimit -f 300; exec {cmd}"], capture_output=True, text=True, env=ENV)
    assert p.returncode == 1, (p.returncode, p.stderr)  # not 128 + SIGXFSZ
    assert "the file-size limit (ulimit -f) was reached" in p.stderr
    h5_complete(out)


@pytest.mark.parametrize("sig", [signal.SIGHUP, signal.SIGUSR1, signal.SIGXCPU])
def test_stop_signals_write_a_checkpoint_say_so_and_resume(tmp_path, reference, sig):
    out = tmp_path / "run"
    proc = subprocess.Popen([RBCFLOW, "run", str(CASES / "compare_ci.toml"), *ARGS, "--out", str(out)], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    while not (out / "fields_00002.h5").exists() and proc.poll() is None:
        time.sleep(0.01)
    proc.send_signal(sig)
    _, err = proc.communicate()
    assert proc.returncode == 128 + sig, err
    assert f"stopped: {signal.Signals(sig).name} at t = " in err
    r = resume(out)
    assert r.returncode == 0, r.stderr
    same_run(out, reference)


def test_a_fatal_signal_ends_with_a_message(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([RBCFLOW, "run", str(CASES / "compare_ci.toml"), *ARGS, "--out", str(out)], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    while not (out / "fields_00001.h5").exists() and proc.poll() is None:
        time.sleep(0.01)
    proc.send_signal(signal.SIGSEGV)
    _, err = proc.communicate()
    assert proc.returncode == -signal.SIGSEGV
    assert "rbcflow: stopped by SIGSEGV" in err and "rbcflow run --resume" in err
