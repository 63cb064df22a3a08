"""Bad command-line input is a clear error (exit 2, no traceback) before any work starts."""

from __future__ import annotations

import os
import re
import socket
import subprocess
import time

import pytest

from ftc_pin import FtcPinError
from ftc_pin.cli import main
from ftc_pin.exceptions import ArgumentError
from ftc_pin.studies.runner import run_all

from .test_campaign import PLAN


def _fails(argv, capsys, match):
    """``main(argv)`` exits 2 with one error line matching ``match`` and starts no run."""
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse: usage, then the error line
        rc = exc.code
    out, err = capsys.readouterr()
    assert rc == 2, out + err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("ftc-pin"), err
    assert re.search(match, last), last
    assert "simulating" not in out, "the error must come before the simulation"
    return last


@pytest.fixture
def place(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir").mkdir()
    return tmp_path


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--out", "nodir/x.html"], r"--out nodir/x.html: the folder .*nodir does not exist"),
        (["--out", "afile/x.html"], r"--out afile/x.html: .*afile is not a folder"),
        (["--out", "adir"], r"--out adir: is a folder; give a file name such as adir/replay.html"),
        (["--out", "adir/"], r"--out adir/: is a folder"),
        (["--dt", "0"], r"argument --dt: 0: expected a finite number > 0"),
        (["--dt=-1e-3"], r"argument --dt: -1e-3: expected a finite number > 0"),
        (["--dt", "nan"], r"argument --dt: nan: expected a finite number > 0"),
        (["--fps", "0"], r"argument --fps: 0: expected a finite number > 0"),
        (["--fps", "-5"], r"argument --fps: -5: expected a finite number > 0"),
        (["--fps", "1e6"], r"argument --fps: 1e6: expected at most 240 frames per second"),
        (["--fps", "abc"], r"argument --fps: 'abc' is not a number"),
        (["--speed", "0"], r"argument --speed: 0: expected a finite number > 0"),
    ],
)
def test_animate_bad_input(place, capsys, argv, match):
    _fails(["animate", *argv], capsys, match)


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--out", "nodir/sub"], r"--out nodir/sub: the folder .*nodir does not exist"),
        (["--out", "afile"], r"--out afile: exists and is not a folder"),
        (["--out", "afile/sub"], r"--out afile/sub: .*afile is not a folder"),
        (["--doc", "adir"], r"--doc adir: is a folder; give a file name such as adir/repro"),
        (["--doc", "afile/x.md"], r"--doc afile/x.md: .*afile is not a folder"),
        (["--workers", "0"], r"argument --workers: 0: expected an integer >= 1"),
        (["--workers", "-2"], r"argument --workers: -2: expected an integer >= 1"),
        (["--workers", "two"], r"argument --workers: 'two' is not an integer"),
        (["--dt", "0"], r"argument --dt: 0: expected a finite number > 0"),
        (["--substeps", "0"], r"argument --substeps: 0: expected an integer >= 1"),
    ],
)
def test_reproduce_bad_input(place, capsys, argv, match):
    _fails(["reproduce", *argv], capsys, match)


def _unwritable(path):
    """Make ``path`` unwritable, even for root (immutable); None if this system cannot."""
    path.chmod(0o444)
    try:
        with open(path, "r+b"):
            pass
    except OSError:
        return path
    if os.geteuid() == 0:
        done = subprocess.run(["chattr", "+i", str(path)], capture_output=True)
        if done.returncode == 0:
            return path
    return None


def test_an_existing_file_that_is_not_writable(place, capsys):
    target = place / "locked.html"
    target.write_text("old")
    if _unwritable(target) is None:
        pytest.skip("cannot make a file unwritable here")
    try:
        _fails(["animate", "--out", str(target)], capsys, r"locked.html: cannot write this file")
        _fails(["reproduce", "--doc", str(target)], capsys, r"locked.html: cannot write this file")
    finally:
        subprocess.run(["chattr", "-i", str(target)], capture_output=True)
        target.chmod(0o644)
    assert target.read_text() == "old"


@pytest.fixture
def plan(tmp_path):
    p = tmp_path / "plan.toml"
    p.write_text(PLAN)
    return p


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--workers", "0"], r"argument --workers: 0: expected an integer >= 1"),
        (["--scheduler", "not-a-url"], r"'not-a-url' is not a Dask scheduler address"),
        (["--scheduler", "tcp://127.0.0.1"], r"is not a Dask scheduler address"),
        (["--scheduler", "tcp://127.0.0.1:99999"], r"port 99999 is not in 1..65535"),
        (["--scheduler-timeout", "0"], r"argument --scheduler-timeout: 0: expected a finite"),
        (["--out", "afile"], r"--out afile: exists and is not a folder"),
        (["--out", "nodir/c"], r"--out nodir/c: the folder .*nodir does not exist"),
    ],
)
def test_campaign_bad_input(place, plan, capsys, argv, match):
    _fails(["campaign", str(plan), *argv], capsys, match)
    assert not (place / "campaign-small").exists()


def test_unreachable_scheduler_is_a_clear_error_within_the_timeout(tmp_path, plan, capsys):
    address = f"tcp://127.0.0.1:{_free_port()}"  # nothing listens there
    t0 = time.monotonic()
    argv = ["campaign", str(plan), "--out", str(tmp_path / "c"), "--scheduler", address]
    last = _fails(
        [*argv, "--scheduler-timeout", "1"],
        capsys,
        rf"cannot reach the Dask scheduler at {address} within 1 s",
    )
    assert time.monotonic() - t0 < 15, "the timeout must bound the wait"
    assert "is it running" in last


def test_the_runner_names_a_bad_scheduler_address():
    with pytest.raises(ArgumentError, match=r"scheduler = 'not-a-url' is invalid"):
        list(run_all(abs, [1, 2], scheduler="not-a-url", progress=False))
    with pytest.raises(ArgumentError, match=r"missing port number"):
        list(run_all(abs, [1, 2], scheduler="tcp://127.0.0.1", progress=False))
    with pytest.raises(ArgumentError, match=r"scheduler_timeout = 0 is invalid"):
        list(run_all(abs, [1, 2], scheduler="tcp://127.0.0.1:1", scheduler_timeout=0))
    with pytest.raises(ArgumentError, match=r"workers = 0 is invalid"):
        list(run_all(abs, [1, 2], workers=0, progress=False))
    with pytest.raises(FtcPinError, match=r"cannot reach the Dask scheduler"):
        addr = f"tcp://127.0.0.1:{_free_port()}"
        list(run_all(abs, [1, 2], scheduler=addr, scheduler_timeout=0.5, progress=False))


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--log", "adir", "info"], r"--log adir: Is a directory"),
        (["--log", "nodir/x.log", "info"], r"--log nodir/x.log: No such file or directory"),
        (["--progress-every", "0", "info"], r"argument --progress-every: 0: expected a finite"),
    ],
)
def test_global_options_bad_input(place, capsys, argv, match):
    _fails(argv, capsys, match)
