"""A campaign stopped by SIGTERM or SIGINT keeps its rows, leaves no process, exits 128+signum.

Also: progress lines when stderr is not a terminal, on stderr and in ``--log FILE``.
Every test kills what it started, whatever happens.
"""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from .test_campaign import PLAN

# 16 scenarios of 10 s: long enough for a signal to land mid-campaign on 2 workers
LONG = (
    PLAN.replace("duration = 2.0", "duration = 10.0")
    .replace("factors = [0.3, 1.0]", "factors = [0.3, 0.5, 0.7, 1.0]")
    .replace("random = { count = 1, factor = [0.2, 0.9], onset = [0.4, 0.8] }\n", "")
)
N_LONG = 16


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "ftc_pin.cli", *args]


def _rows(out: Path) -> list[Path]:
    d = out / "rows"
    return sorted(d.glob("*.json")) if d.is_dir() else []


class _Tree:
    """The processes started by a command, remembered as they appear (pid, start time)."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.proc = proc
        self.seen: dict[int, float] = {}

    def poll(self) -> None:
        try:
            for c in psutil.Process(self.proc.pid).children(recursive=True):
                try:
                    self.seen.setdefault(c.pid, c.create_time())
                except psutil.Error:
                    pass
        except psutil.Error:
            pass

    def workers(self) -> list[psutil.Process]:
        """The pool's worker processes among those alive."""
        out = []
        for p in self.alive():
            try:
                if any("spawn_main" in a for a in p.cmdline()):
                    out.append(p)
            except psutil.Error:
                pass
        return out

    def alive(self) -> list[psutil.Process]:
        out = []
        for pid, t in self.seen.items():
            try:
                p = psutil.Process(pid)
                if p.create_time() == t and p.status() != psutil.STATUS_ZOMBIE:
                    out.append(p)
            except psutil.Error:
                pass
        return out

    def wait_gone(self, within: float) -> list[psutil.Process]:
        deadline = time.monotonic() + within
        while (left := self.alive()) and time.monotonic() < deadline:
            time.sleep(0.1)
        return left

    def kill_all(self) -> None:
        for p in self.alive():
            try:
                p.kill()
            except psutil.Error:
                pass
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10)


def _start_and_wait_for_rows(plan: Path, out: Path, n: int, *args: str) -> _Tree:
    """Start ``ftc-pin campaign`` on 2 workers; return once ``n`` rows exist."""
    proc = subprocess.Popen(
        _cli(*args, "campaign", str(plan), "--out", str(out), "--workers", "2"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    tree = _Tree(proc)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(_rows(out)) < n and proc.poll() is None:
        tree.poll()
        time.sleep(0.05)
    tree.poll()
    return tree


def _stop(tree: _Tree, sig: signal.Signals, out: Path) -> set[str]:
    """Send ``sig`` mid-campaign and check the clean stop; return the rows kept."""
    assert tree.proc.poll() is None, tree.proc.communicate()
    before = {p.stem for p in _rows(out)}
    assert len(before) < N_LONG, "the signal should land mid-campaign"
    assert len(tree.seen) >= 2, "two workers were running"
    t0 = time.monotonic()
    tree.proc.send_signal(sig)
    _, err = tree.proc.communicate(timeout=20)
    assert time.monotonic() - t0 < 8, "it stops within a few seconds"
    assert tree.proc.returncode == 128 + sig, err
    assert f"stopped by signal {sig.name}; finished runs were kept" in err
    assert "Traceback" not in err and "leaked" not in err
    assert not tree.wait_gone(5.0), "a process of the campaign survived it"
    rows = _rows(out)
    assert before <= {p.stem for p in rows}, "every finished row is kept"
    for p in rows:
        assert json.loads(p.read_text())["scenario"] == p.stem
    assert not [p for p in (out / "rows").iterdir() if p.suffix != ".json" and p.is_file()]
    return {p.stem for p in rows}


@pytest.fixture
def long_plan(tmp_path):
    p = tmp_path / "long.toml"
    p.write_text(LONG)
    return p


def test_sigint_and_sigterm_stop_the_campaign_cleanly_and_a_rerun_resumes(long_plan, tmp_path):
    out = tmp_path / "c"
    log = tmp_path / "rerun.log"
    tree = _start_and_wait_for_rows(long_plan, out, 1)
    try:
        kept = _stop(tree, signal.SIGINT, out)  # 130
        assert kept
    finally:
        tree.kill_all()
    # the rerun computes only the missing rows; then SIGTERM stops it as cleanly
    tree = _start_and_wait_for_rows(long_plan, out, len(kept) + 1, "--log", str(log))
    try:
        assert f"campaign small: {N_LONG - len(kept)} runs to do" in log.read_text()
        again = _stop(tree, signal.SIGTERM, out)  # 143
        assert kept < again
    finally:
        tree.kill_all()


def test_workers_end_when_the_campaign_is_killed(long_plan, tmp_path):
    # SIGKILL runs no clean-up at all: the workers notice that their parent is gone
    tree = _start_and_wait_for_rows(long_plan, tmp_path / "k", 0)
    try:
        deadline = time.monotonic() + 60
        while len(tree.workers()) < 2 and time.monotonic() < deadline:
            tree.poll()
            time.sleep(0.05)
        assert len(tree.workers()) == 2 and tree.proc.poll() is None
        tree.proc.kill()
        tree.proc.wait(timeout=10)
        assert not tree.wait_gone(5.0), "the workers outlived the killed campaign"
    finally:
        tree.kill_all()


def test_progress_lines_when_not_on_a_terminal(tmp_path):
    plan = tmp_path / "plan.toml"
    plan.write_text(PLAN)
    log = tmp_path / "run.log"
    out = tmp_path / "c"
    argv = ["--progress-every", "0.2", "--log", str(log), "campaign", str(plan), "--out", str(out)]
    proc = subprocess.Popen(
        _cli(*argv, "--workers", "1"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,  # a pipe, not a terminal
        text=True,
    )
    tree = _Tree(proc)
    try:
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
    finally:
        tree.kill_all()
    line = re.compile(
        r"campaign small: (\d+)/10 done \(\d+ %\), [\d.]+ runs/s, elapsed [\d.]+ s, ETA (\S+)"
    )
    lines = [m for m in map(line.search, err.splitlines()) if m]
    assert "campaign small: 10 runs to do" in err
    assert len(lines) >= 2, err  # periodic lines while it runs, then the final one
    assert lines[-1].group(1) == "10" and lines[-1].group(2) == "0"
    assert [int(m.group(1)) for m in lines] == sorted(int(m.group(1)) for m in lines)
    logged = log.read_text()
    assert "campaign small: 10 runs to do" in logged
    assert [m.group(0) for m in map(line.search, logged.splitlines()) if m] == [
        m.group(0) for m in lines
    ]
