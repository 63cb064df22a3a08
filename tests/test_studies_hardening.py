"""Hardening of the studies: signals, a bad Dask scheduler, deep TOML, ignored values, warnings.

One test per finding of an adversarial pass (A to E); each fails if its fix is reverted.
"""

from __future__ import annotations

import dataclasses
import gc
import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time

import pytest

from ftc_pin import FtcPinError
from ftc_pin.cli import main
from ftc_pin.exceptions import ArgumentError, CampaignError
from ftc_pin.sim.scenario import Scenario
from ftc_pin.studies.benchmark import evaluate
from ftc_pin.studies.benchmark.cases import cases
from ftc_pin.studies.benchmark.tune import MAX_TRIALS, tune
from ftc_pin.studies.campaign import load_campaign, run_campaign, run_scenario
from ftc_pin.studies.campaign.spec import ScenarioSpec
from ftc_pin.studies.campaign.validate import plan_size
from ftc_pin.studies.runner import Interrupted, run_all

PLAN = textwrap.dedent(
    """
    [campaign]
    name = "tiny"
    duration = 1.0
    dt = 1e-3
    {head}

    [[robots]]
    source = "two_link"
    gravity = 9.8
    reference = {{ kind = "paper" }}
    {robot}

    [[controllers]]
    name = "CTC-PD"
    kind = "computed_torque"
    gains = "two_link"

    [faults]
    {faults}
    """
)
LOE = 'kind = "loss_of_effectiveness"\njoints = ["joint2"]\nfactors = [0.5, 1.0]\nonsets = [0.3]'


def _plan(tmp_path, *, head="", robot="", faults=LOE, name="plan.toml"):
    path = tmp_path / name
    path.write_text(PLAN.format(head=head, robot=robot, faults=faults))
    return path


# ------------------------------------------------------------------ A: signals
def _swallows_a_signal(x):
    """A run that turns a signal into a result, as a broad ``except Exception`` does."""
    if x == 0:
        return "done"
    try:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)
    except Exception:
        pass
    return "swallowed"


def _swallows_one_of_two(x):
    try:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)
    except Exception:
        pass
    os.kill(os.getpid(), signal.SIGTERM)  # a second signal must stop it
    time.sleep(5)
    return "ran on"


def test_a_signals_stop_the_runs_and_never_become_rows(tmp_path, monkeypatch):
    # the runner: a run that swallowed the signal gives no result, and the rest do not run
    got = []
    with pytest.raises(Interrupted, match="SIGTERM"):
        for i, out in run_all(_swallows_a_signal, [0, 1, 0], workers=1, progress=False):
            got.append((i, out))
    assert got == [(0, "done")]
    # a second signal stops a run that swallowed the first, at once
    t0 = time.monotonic()
    with pytest.raises(Interrupted):
        list(run_all(_swallows_one_of_two, [0], workers=1, progress=False))
    assert time.monotonic() - t0 < 4

    # a campaign's run and a benchmark's run raise it instead of making a failed row
    def interrupted(*a, **k):
        raise Interrupted(signal.SIGTERM)

    spec = load_campaign(_plan(tmp_path)).scenarios()[0]
    monkeypatch.setattr(ScenarioSpec, "scenario", interrupted)
    with pytest.raises(Interrupted):
        run_scenario(spec)
    monkeypatch.undo()
    monkeypatch.setattr(Scenario, "run", interrupted)  # inside the run, in both studies
    with pytest.raises(Interrupted):
        run_scenario(spec)
    case = cases("two_link", "ideal", "train")[0]
    with pytest.raises(Interrupted):
        evaluate.run_case(("CTC-PD", {}, case))

    # the tuning budget is bounded, in the API and on the command line
    with pytest.raises(ArgumentError, match=r"trials = 1000000000000 .*MAX_TRIALS = 100000"):
        tune(["two_link"], ["ideal"], tmp_path / "t", trials=10**12)
    assert MAX_TRIALS == 100_000
    with pytest.raises(SystemExit):
        main(["tune", "--trials", "1000000000000", "--out", str(tmp_path / "t2")])

    # the command on a real campaign: SIGTERM during the second run keeps the first row only
    text = _plan(tmp_path, faults=LOE.replace("[0.5, 1.0]", "[1.0, 0.5]")).read_text()
    plan = tmp_path / "long.toml"
    plan.write_text(text.replace("duration = 1.0", "duration = 8.0").replace("1e-3", "1e-4"))
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "ftc_pin.cli", "campaign", str(plan), "--out", str(out)]
    proc = subprocess.Popen(
        [*argv, "--workers", "1"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.monotonic() + 120
        while not list((out / "rows").glob("*.json")) and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(0.5)  # into the second run
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=20)
    finally:
        proc.kill()
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert err.strip().splitlines()[-1] == (
        "ftc-pin: stopped by signal SIGTERM; finished runs were kept"
    )
    assert len(list((out / "rows").glob("*.json"))) == 1
    csv = (out / "results.csv").read_text()
    assert "Interrupted" not in csv and len(csv.strip().splitlines()) == 2


# ------------------------------------------------------------------ B: a bad scheduler
def _server(reply: bytes | None):
    """A TCP server on a free port that answers ``reply`` (or nothing) to every connection."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(8)
    s.settimeout(0.2)
    stop = threading.Event()
    held = []

    def serve():
        while not stop.is_set():
            try:
                c, _ = s.accept()
            except OSError:
                continue
            if reply is None:
                held.append(c)  # accept, read nothing, say nothing
            else:
                c.sendall(reply)
                c.close()
        for c in held:
            c.close()
        s.close()

    threading.Thread(target=serve, daemon=True).start()
    return f"tcp://127.0.0.1:{s.getsockname()[1]}", stop


def test_b_a_server_that_is_not_a_dask_scheduler_is_a_clear_error_within_the_timeout():
    pytest.importorskip("distributed")
    garbage, stop1 = _server(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n" * 4)
    silent, stop2 = _server(None)
    try:
        t0 = time.monotonic()
        with pytest.raises(FtcPinError, match=rf"{garbage}: not a Dask scheduler \(MemoryError"):
            list(run_all(abs, [1, 2], scheduler=garbage, scheduler_timeout=2, progress=False))
        t1 = time.monotonic()
        with pytest.raises(
            FtcPinError, match=rf"cannot reach the Dask scheduler at {silent} within 1 s"
        ):
            list(run_all(abs, [1, 2], scheduler=silent, scheduler_timeout=1, progress=False))
        t2 = time.monotonic()
    finally:
        stop1.set()
        stop2.set()
    assert t1 - t0 < 6 and t2 - t1 < 6


# ------------------------------------------------------------------ C: deep TOML
def test_c_a_deeply_nested_toml_file_is_a_campaign_error(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    # no garbage collection near the recursion limit: a finalizer of an earlier test's
    # object run there would itself overflow (an "unraisable" error pytest reports here)
    gc.collect()
    gc.disable()
    try:
        with pytest.raises(CampaignError, match=rf"{path}: arrays or tables nested too deeply"):
            load_campaign(path)
    finally:
        gc.enable()


# ------------------------------------------------------------------ D: ignored values
def test_d_values_that_would_be_ignored_are_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    locked = 'kind = "locked"\njoints = ["joint1", "joint2"]\nonsets = [0.3]'
    # a locked fault has no factor: factors or random.factor are refused ...
    with pytest.raises(
        CampaignError, match=r'faults.factors = \[0.5, 1.0\] with faults.kind = "locked"'
    ):
        load_campaign(_plan(tmp_path, faults=locked + "\nfactors = [0.5, 1.0]"))
    rnd = locked + "\nrandom = { count = 2, factor = [0.1, 1.0], onset = [0.1, 0.5] }"
    with pytest.raises(CampaignError, match=r"faults.random.factor = \[0.1, 1.0\]; expected no"):
        load_campaign(_plan(tmp_path, faults=rnd))
    # ... and without them, one run per joint and onset, factor NaN in the row
    c = load_campaign(_plan(tmp_path, faults=locked))
    assert c.fault_list() == [("locked", "joint1", None, 0.3), ("locked", "joint2", None, 0.3)]
    assert plan_size(c)[0] == len(c.scenarios()) == 2
    mixed = load_campaign(
        _plan(
            tmp_path,
            faults=locked.replace('"locked"', '["locked", "bias"]') + "\nfactors = [1.0, 2.0]",
        )
    )
    assert plan_size(mixed)[0] == len(mixed.scenarios()) == 2 + 4
    # min_hold >= duration: no run could recover
    with pytest.raises(
        CampaignError, match=r"campaign.min_hold = 100.0 with campaign.duration = 1.0"
    ):
        load_campaign(_plan(tmp_path, head="min_hold = 100.0"))
    with pytest.raises(CampaignError, match=r"campaign.min_hold = 1.0 with campaign.duration"):
        load_campaign(_plan(tmp_path, head="min_hold = 1.0"))  # given: even the default
    with pytest.raises(CampaignError, match=r"campaign.min_hold = 100.0 with campaign.dur"):
        dataclasses.replace(load_campaign(_plan(tmp_path)), min_hold=100.0)  # in Python
    # a seed with the ideal plant changes nothing
    for plant in ('{ preset = "ideal", seed = 3 }', "{ seed = 3 }"):
        with pytest.raises(
            CampaignError, match=r"robots\[0\].plant.seed = 3; expected no seed with the ideal"
        ):
            load_campaign(_plan(tmp_path, robot=f"plant = {plant}"))
    # plant = {} and preset = "ideal" are the plant that is omitted: one id, and a duplicate
    # robot is named with the file by the command
    ideal = load_campaign(_plan(tmp_path, robot='plant = { preset = "ideal" }')).scenarios()
    assert [s.id for s in ideal] == [s.id for s in load_campaign(_plan(tmp_path)).scenarios()]
    twice = _plan(tmp_path, robot='plant = {}\n\n[[robots]]\nsource = "two_link"\ngravity = 9.8')
    with pytest.raises(
        CampaignError, match=r"scenario \w+ \(robots\[0, 1\], .* is described twice"
    ):
        load_campaign(twice).check()
    assert main(["campaign", str(twice), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"ftc-pin: error: {twice}: campaign 'tiny': scenario" in err and "twice" in err
    # --scheduler-timeout without --scheduler
    assert main(["campaign", str(_plan(tmp_path)), "--scheduler-timeout", "5"]) == 2
    assert "--scheduler-timeout 5 without --scheduler" in capsys.readouterr().err
    assert not (tmp_path / "o").exists() and not (tmp_path / "campaign-tiny").exists()


# ------------------------------------------------------------------ E: one clean warning
def test_e_a_set_apart_row_is_one_clean_warning_line_once_per_run(tmp_path):
    plan = _plan(tmp_path, faults=LOE.replace("[0.5, 1.0]", "[1.0]"))
    out = tmp_path / "out"
    run_campaign(load_campaign(plan), out, workers=1, progress=False)
    (out / "rows" / "0123456789abcdef.json").write_text("{}")  # not in the plan: stays there
    argv = [sys.executable, "-m", "ftc_pin.cli", "campaign", str(plan), "--out", str(out)]
    run = subprocess.run([*argv, "--workers", "1"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    lines = [ln for ln in run.stderr.splitlines() if "not in this plan" in ln]
    assert lines == [
        f"ftc-pin: warning: {out / 'rows'}: 1 row file(s) of scenarios that are not in this "
        "plan; not read"
    ], run.stderr
    assert "UserWarning" not in run.stderr and "RowWarning" not in run.stderr
    assert "warnings.warn" not in run.stderr and "load_rows(" not in run.stderr
