"""The diagnosis as it stands, on the benchmark's faithful Panda: false alarms and detections
under the robot's rules and the model mismatch (issue 18, item 6: a measurement, not a fix).

The residual is the one of ``docs/diagnosis.md`` (momentum observer K_O = 50 /s, two
post-filter stages at 50 /s, the nominal drive and sensor models, no payload model:
the payload changes from run to run). Thresholds are calibrated, by the "max" method
with a 1.5 margin, on healthy runs of the benchmark's *training* rig (its path,
payload, spread), then judged on the *test* rigs:

- false alarms over ``--hours`` of healthy operation on the test paths, payloads,
  link spreads and noise seeds (every event of a healthy run is a false alarm);
- on the benchmark's recoverable test faults: the detection delay (first event
  after the onset) and the isolation (that event names the faulted joint).

Every run uses the benchmark's tuned CTC-PID (``benchmark-out/presets.json``, or its
``for_robot`` design without it), the controller the diagnosis observes.

    python scripts/diagnosis_mismatch.py                 # about 15 min on 2 cores
    python scripts/diagnosis_mismatch.py --hours 0.05 --faults 6   # a smoke run
    python scripts/diagnosis_mismatch.py --know friction,filter --hours 0.1

**What must the observer know?** ``--know`` hands the observer what a Franka's
controller can know but the default residual does not use, one item at a time,
calibration included:

- ``filter``: the torque the robot was actually sent, libfranka's 100 Hz
  low-pass included (the recorded wire command plus the robot's own gravity;
  on a Franka, ``tau_J_d`` and the robot's gravity model), instead of the
  controller's command;
- ``friction``: the identified Panda friction (Gaz et al. 2019, the plant's own,
  at the measured speed) added to the torque the observer balances (it then
  passes through the nominal drive model with the command: 2 ms of delay and
  lag that the plant's friction does not have).

Neither the payload (it changes from run to run) nor the 0.2 sin(q') disturbance
is known in any variant.

It prints its figures; nothing is written to the docs.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from ftc_pin import SigmoidFriction
from ftc_pin.analysis.feasibility import check_feasible
from ftc_pin.diagnosis import ResidualSettings, calibrate_thresholds, diagnose, replay
from ftc_pin.diagnosis import metrics as dm
from ftc_pin.sim.loop import simulate
from ftc_pin.studies.benchmark.cases import (
    DT,
    DURATION,
    PAYLOADS,
    TEST_PATHS,
    Case,
    cases,
    model_of,
)
from ftc_pin.studies.benchmark.families import family
from ftc_pin.studies.runner import run_all

ROOT = Path(__file__).resolve().parents[1]
CONTROLLER = "CTC-PID"
SKIP = 0.1


def _params(path: Path = ROOT / "benchmark-out" / "presets.json") -> dict:
    if not path.exists():
        return {}
    for p in json.loads(path.read_text())["presets"]:
        if p["robot"] == "panda" and p["plant"] == "faithful" and p["controller"] == CONTROLLER:
            return dict(p["params"])
    return {}


def _settings(rig) -> ResidualSettings:
    return ResidualSettings(
        gain=50.0, filter_gain=50.0, filter_stages=2, drive=rig.actuators, sensors=rig.sensors
    )


def _run(case: Case, params: dict):
    rig, ref = case.rig(), case.reference()
    q0, v0, _ = ref.evaluate(0.0)
    model = model_of("panda")
    ctrl = family(CONTROLLER).make(model, DT, params, latency=rig.latency, drive=rig.actuators)
    res = simulate(
        model,
        ctrl,
        ref,
        duration=DURATION,
        dt=DT,
        faults=case.faults(),
        disturbance=rig.disturbance,
        q0=q0,
        v0=v0,
        plant=rig.plant,
        actuators=rig.actuators,
        sensors=rig.sensors,
        safety=rig.safety,
        robot_gravity=rig.robot_gravity,
        progress=False,
    )
    return res, rig


KNOWN = ("filter", "friction")


def _observed_torque(res, know: frozenset) -> np.ndarray:
    """The torque the observer balances: the command, or what ``know`` adds to it."""
    tau = res.tau_cmd
    if "filter" in know and "tau_sent" in res.extras:
        tau = res.extras["tau_sent"] + res.extras.get("tau_robot", 0.0)
    if "friction" in know:
        fric = SigmoidFriction.panda()
        tau = tau - np.array([fric.torque(v) for v in res.v_meas])
    return tau


def run_calibration(args: tuple) -> np.ndarray:
    case, params, know = args
    res, rig = _run(case, params)
    tau = _observed_torque(res, know)
    return replay(model_of("panda"), DT, res.q_meas, res.v_meas, tau, _settings(rig))["residual"]


def run_judged(args: tuple) -> dict:
    case, params, thresholds, know = args
    res, rig = _run(case, params)
    th = replace(thresholds, settings=_settings(rig))  # the same drive and sensor models
    if know:
        res = replace(res, tau_cmd=_observed_torque(res, know))
    d = diagnose(res, None, th)
    return {
        "case": case.label,
        "joint": case.joint,
        "onset": case.onset,
        "stopped": res.stopped,
        "time": float(res.t[-1] - SKIP),
        "events": [(ev.time, tuple(ev.joints)) for ev in d.events],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hours", type=float, default=1.0, help="healthy operation to judge")
    ap.add_argument("--faults", type=int, default=None, help="at most this many test faults")
    ap.add_argument("--calibration-runs", type=int, default=8)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument(
        "--know",
        default="",
        help=f"comma-separated, of {', '.join(KNOWN)}: what the observer is given (docstring)",
    )
    ap.add_argument(
        "--presets",
        type=Path,
        default=ROOT / "benchmark-out" / "presets.json",
        help="the benchmark's tuned presets (the controller's; default: benchmark-out's)",
    )
    a = ap.parse_args()
    know = frozenset(k for k in a.know.split(",") if k)
    if not know <= set(KNOWN):
        ap.error(f"--know: {sorted(know - set(KNOWN))} not one of {', '.join(KNOWN)}")
    params = _params(a.presets)
    print(f"controller {CONTROLLER} {params or '(for_robot)'}")
    print(f"the observer knows: {', '.join(sorted(know)) or 'the model only'}")
    train = next(c for c in cases("panda", "faithful", "train") if c.joint is None)
    cal = [(replace(train, seed=1 + i), params, know) for i in range(a.calibration_runs)]
    runs = [r for _, r in run_all(run_calibration, cal, workers=a.workers, progress=False)]
    settings = _settings(train.rig())
    th = calibrate_thresholds(
        runs, 1.0, DT, margin=1.5, persistence=5, skip=SKIP, settings=settings
    )
    print("thresholds [N m]:", np.round(th.array(), 4))
    n = max(1, math.ceil(a.hours * 3600 / (DURATION - SKIP)))
    healthy = [
        Case(
            "panda",
            "faithful",
            None,
            1.0,
            0.0,
            2000 + i,
            "test",
            TEST_PATHS[i % 3],
            (i // 3) % len(PAYLOADS["test"]),
            3000 + i,
        )  # fmt: skip
        for i in range(n)
    ]
    faults = []
    for c in cases("panda", "faithful", "test"):
        if c.joint is None:
            continue
        rig = c.rig()
        if check_feasible(
            rig.plant, c.reference(), c.faults(), DURATION, disturbance=rig.disturbance
        ).recoverable:
            faults.append(c)
    faults = faults[: a.faults] if a.faults else faults
    items = [(c, params, th, know) for c in healthy + faults]
    rows = [r for _, r in run_all(run_judged, items, workers=a.workers, desc="diagnosis")]
    hv = [r for r in rows if r["joint"] is None]
    fv = [r for r in rows if r["joint"] is not None]
    alarms = sum(len(r["events"]) for r in hv)
    hours = sum(r["time"] for r in hv) / 3600
    runs_alarmed = sum(bool(r["events"]) for r in hv)
    print(
        f"healthy: {len(hv)} runs, {hours:.2f} h, {alarms} false alarms in {runs_alarmed} runs "
        f"({dm.false_alarms_per_hour(alarms, hours * 3600):.3g} per hour; "
        f"{sum(r['stopped'] for r in hv)} runs stopped by the robot's rules)"
    )
    delays, right, early = [], 0, 0
    for r in fv:
        before = [e for e in r["events"] if e[0] < r["onset"]]
        after = [e for e in r["events"] if e[0] >= r["onset"]]
        early += bool(before)
        if after:
            delays.append(after[0][0] - r["onset"])
            right += r["joint"] in after[0][1]
    d = np.array(delays)
    print(
        f"faults: {len(fv)} recoverable; detected {len(d)}; first event on the right joint "
        f"{right}; alarms before the onset in {early}; delay median "
        f"{np.median(d) * 1e3 if d.size else math.nan:.1f} ms, within 50 ms "
        f"{int((d <= 0.05).sum())}, worst {d.max() * 1e3 if d.size else math.nan:.1f} ms"
    )


if __name__ == "__main__":
    main()
