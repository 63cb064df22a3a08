"""The diagnosis on the benchmark's faithful Panda: false alarms and detections under the
robot's rules and the model mismatch (issue 18, item 6), for two residuals judged on the
same runs.

- ``fixed``: the residual of ``docs/diagnosis.md`` (momentum observer K_O = 50 /s, two
  post-filter stages at 50 /s, the nominal drive and sensor models, no payload model:
  the payload changes from run to run); thresholds by the "max" method with a 1.5
  margin, the first 0.1 s of each run left out.
- ``learned``: the same residual with the model's error learned online
  (``ftc_pin.diagnosis.Learning()``: a payload on the hand's body, a friction and an
  offset per joint, by a Kalman filter) and the innovation judged; margin 2, the first
  0.5 s left out. These settings (the process noise 3e-6, the margin, the start-up)
  were chosen on development runs disjoint from everything judged here (paths 4-6,
  seeds from 5000, spreads from 6000), with the first version's calibration; the
  varied calibration below uses paths 4-6 too (other seeds and spreads).

Thresholds are calibrated on 12 healthy runs disjoint from every judged one
(``--calibration varied``, the default): the benchmark's training path (100) and the
development paths 4-6, each with the training payload (1.0 kg) and the two
calibration payloads (2.0 and 3.0 kg: with the training one they span the Panda's
rated 3 kg, at places no test payload has), link spreads 1-12 and noise seeds 1-12.
``--calibration training`` calibrates as the first version did, on 8 runs of the
benchmark's training rig alone (its path, payload and spread; seeds 1-8). The varied
calibration was made after the first version's test run: its false alarms came mostly
with the 2.5 kg test payload, above the 1.0 kg it was calibrated with. So the healthy
test runs that run saw (seeds 2000+, spreads 3000+, ``--healthy-base 2000``) are no
longer held out for it: by default a healthy set drawn afresh is judged (seeds
10000+, spreads 11000+; the same test paths and payloads, which the benchmark
fixes). Then both
residuals are judged on the *test* rigs:

- false alarms over ``--hours`` of healthy operation on the test paths, payloads,
  link spreads and noise seeds (every event of a healthy run is a false alarm);
- on the benchmark's recoverable test faults: the detection delay (first event
  after the onset) and the isolation (that event names the faulted joint); "both"
  counts the faults whose first event after the onset names the faulted joint within
  50 ms. A fault counts as *above its threshold* when the command it removes,
  (1 - e) |tau_cmd| over the 50 ms after its onset, exceeds that residual's threshold
  on its joint; the two residuals' thresholds differ, so these are different subsets
  of the faults ("both" compares them on the same faults). "Detected" and the median
  delay count a first event on any joint.

Every run uses the benchmark's tuned CTC-PID (``benchmark-out/presets.json``, or its
``for_robot`` design without it), the controller the diagnosis observes.

    python scripts/diagnosis_mismatch.py                 # about 50 min on 2 cores (shared)
    python scripts/diagnosis_mismatch.py --hours 0.05 --faults 6   # a smoke run
    python scripts/diagnosis_mismatch.py --know friction,filter --hours 0.1
    python scripts/diagnosis_mismatch.py --misses diagnosis-out/rows.json   # after --rows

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
is known in any variant; the ``learned`` residual learns what it can of them.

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
from ftc_pin.diagnosis import (
    Learning,
    ResidualSettings,
    calibrate_thresholds,
    diagnose,
    persistent_level,
    replay,
)
from ftc_pin.diagnosis import metrics as dm
from ftc_pin.sim.loop import simulate
from ftc_pin.studies.benchmark.cases import (
    DT,
    DURATION,
    PAYLOADS,
    TEST_PATHS,
    TRAIN_PATH,
    Case,
    cases,
    model_of,
)
from ftc_pin.studies.benchmark.families import family
from ftc_pin.studies.runner import run_all

ROOT = Path(__file__).resolve().parents[1]
CONTROLLER = "CTC-PID"
#: per residual: what it learns, the thresholds' margin, the start-up left out [s]
VARIANTS = {
    "fixed": (None, 1.5, 0.1),
    "learned": (Learning(), 2.0, 0.5),
}


def _params(path: Path = ROOT / "benchmark-out" / "presets.json") -> dict:
    if not path.exists():
        return {}
    for p in json.loads(path.read_text())["presets"]:
        if p["robot"] == "panda" and p["plant"] == "faithful" and p["controller"] == CONTROLLER:
            return dict(p["params"])
    return {}


def _settings(rig, variant: str) -> ResidualSettings:
    return ResidualSettings(
        gain=50.0,
        filter_gain=50.0,
        filter_stages=2,
        drive=rig.actuators,
        sensors=rig.sensors,
        learn=VARIANTS[variant][0],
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


def run_calibration(args: tuple) -> dict:
    case, params, know = args
    res, rig = _run(case, params)
    tau = _observed_torque(res, know)
    panda = model_of("panda")
    out: dict = {
        v: replay(panda, DT, res.q_meas, res.v_meas, tau, _settings(rig, v))["residual"]
        for v in VARIANTS
    }
    out["stopped"] = bool(res.stopped)
    return out


def run_judged(args: tuple) -> dict:
    case, params, thresholds, know, levels = args
    res, rig = _run(case, params)
    out = {
        "case": case.label,
        "joint": case.joint,
        "onset": case.onset,
        "stopped": res.stopped,
        "duration": float(res.t[-1]),
    }
    if case.joint is not None:  # the command the fault removes, over 50 ms from its onset
        k, w = int(round(case.onset / DT)), int(round(0.05 / DT))
        out["removed"] = float(
            (1 - case.factor) * np.abs(res.tau_cmd[k : k + w, case.joint]).mean()
        )
    if know:
        res = replace(res, tau_cmd=_observed_torque(res, know))
    for v, th in thresholds.items():
        th = replace(th, settings=_settings(rig, v))  # the same drive and sensor models
        d = diagnose(res, None, th)
        out[v] = [(ev.time, tuple(ev.joints)) for ev in d.events]
        if levels and case.joint is None:  # the largest level held, with no firing's freeze
            r = replay(model_of("panda"), DT, res.q_meas, res.v_meas, res.tau_cmd, th.settings)
            skip = int(round(VARIANTS[v][2] / DT))
            held = persistent_level(r["residual"][skip:], 5) / th.array()
            out[f"{v} level"] = float(held.max())
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hours", type=float, default=1.0, help="healthy operation to judge")
    ap.add_argument("--faults", type=int, default=None, help="at most this many test faults")
    ap.add_argument(
        "--calibration",
        choices=("varied", "training"),
        default="varied",
        help="calibrate on paths and payloads disjoint from the test (varied, 12 runs) or on "
        "the benchmark's training rig alone (training, 8 runs; the first version)",
    )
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
    ap.add_argument(
        "--figure",
        type=Path,
        default=None,
        help="draw both residuals on one healthy test run and one test fault into this PNG",
    )
    ap.add_argument(
        "--figure-only", action="store_true", help="with --figure: calibrate, draw, stop"
    )
    ap.add_argument(
        "--healthy-base",
        type=int,
        default=10000,
        help="the healthy test runs' noise seeds from this, their spreads from it + 1000 "
        "(default 10000: drawn afresh for the varied calibration; 2000: the first version's)",
    )
    ap.add_argument(
        "--levels",
        action="store_true",
        help="also replay each healthy run without a firing's freeze and keep its largest "
        "level held for the persistence, over its threshold (in --rows; --false-alarms "
        "prints them)",
    )
    ap.add_argument(
        "--false-alarms",
        type=Path,
        default=None,
        metavar="ROWS",
        help="print which healthy runs of a --rows file raised false alarms, and stop",
    )
    ap.add_argument(
        "--misses",
        type=Path,
        default=None,
        metavar="ROWS",
        help="print which faults above its thresholds each residual of a --rows file did not "
        "name within 50 ms (not detected, later, first on another joint), and stop",
    )
    ap.add_argument(
        "--rows",
        type=Path,
        default=None,
        help="write every judged run's events per residual to this JSON file (per-run files "
        "stay out of git)",
    )
    a = ap.parse_args()
    if a.false_alarms is not None:
        print("\n".join(false_alarms(json.loads(a.false_alarms.read_text())["rows"])))
        return
    if a.misses is not None:
        print("\n".join(misses(json.loads(a.misses.read_text()))))
        return
    if a.figure_only and a.figure is None:
        ap.error("--figure-only needs --figure PATH")
    know = frozenset(k for k in a.know.split(",") if k)
    if not know <= set(KNOWN):
        ap.error(f"--know: {sorted(know - set(KNOWN))} not one of {', '.join(KNOWN)}")
    params = _params(a.presets)
    print(f"controller {CONTROLLER} {params or '(for_robot)'}")
    print(f"the observer knows: {', '.join(sorted(know)) or 'the model only'}")
    train = next(c for c in cases("panda", "faithful", "train") if c.joint is None)
    if a.calibration == "training":
        cal = [(replace(train, seed=1 + i), params, know) for i in range(8)]
    else:
        n_cal = len(CALIBRATION_PATHS) * len(CALIBRATION_PAYLOADS)
        cal = [(_calibration_case(i), params, know) for i in range(n_cal)]
    print(f"calibrated on: {'; '.join(c.label for c, _, _ in cal)}")
    done = dict(run_all(run_calibration, cal, workers=a.workers, progress=False))
    runs = [done[i] for i in range(len(cal))]
    stopped = [c.label for (c, _, _), r in zip(cal, runs, strict=True) if r["stopped"]]
    if stopped:
        ap.error(f"calibration runs stopped by the robot's rules: {'; '.join(stopped)}")
    thresholds = {}
    for v, (_, margin, skip) in VARIANTS.items():
        thresholds[v] = calibrate_thresholds(
            [r[v] for r in runs],
            1.0,
            DT,
            margin=margin,
            persistence=5,
            skip=skip,
            settings=_settings(train.rig(), v),
        )
        print(f"{v}: thresholds [N m]:", np.round(thresholds[v].array(), 4))
    n = max(1, math.ceil(a.hours * 3600 / (DURATION - VARIANTS["fixed"][2])))
    if a.figure is not None:
        figure(a.figure, thresholds, params, know, a.healthy_base)
        if a.figure_only:
            return
    healthy = [_healthy_case(i, a.healthy_base) for i in range(n)]
    faults = _recoverable_faults()
    faults = faults[: a.faults] if a.faults is not None else faults
    items = [(c, params, thresholds, know, a.levels) for c in healthy + faults]
    rows = [r for _, r in run_all(run_judged, items, workers=a.workers, desc="diagnosis")]
    if a.rows is not None:
        a.rows.parent.mkdir(parents=True, exist_ok=True)
        a.rows.write_text(
            json.dumps(
                {
                    "thresholds": {v: th.array().tolist() for v, th in thresholds.items()},
                    "rows": rows,
                },
                default=float,
            )
        )
        print(f"rows: {a.rows}")
    hv = [r for r in rows if r["joint"] is None]
    fv = [r for r in rows if r["joint"] is not None]
    print(f"{sum(r['stopped'] for r in hv)} healthy runs stopped by the robot's rules")
    table = [
        "| residual | thresholds [N m], joints 1-7 | false alarms (runs with one) | detected "
        "| within 50 ms | right joint first | both | median delay | above its threshold: "
        "both |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for v, th in thresholds.items():
        skip = VARIANTS[v][2]
        alarms = sum(len(r[v]) for r in hv)
        hours = sum(r["duration"] - skip for r in hv) / 3600
        alarmed = sum(bool(r[v]) for r in hv)
        delays, right, early, above, above_ok, both = [], 0, 0, 0, 0, 0
        h = th.array()
        for r in fv:
            before = [e for e in r[v] if e[0] < r["onset"]]
            after = [e for e in r[v] if e[0] >= r["onset"]]
            early += bool(before)
            ok = False
            if after:
                delays.append(after[0][0] - r["onset"])
                hit = r["joint"] in after[0][1]
                right += hit
                ok = hit and delays[-1] <= 0.05
            both += ok
            if r["removed"] > h[r["joint"]]:
                above += 1
                above_ok += ok
        d = np.array(delays)
        med = np.median(d) * 1e3 if d.size else math.nan
        print(
            f"{v}: healthy: {len(hv)} runs, {hours:.2f} h, {alarms} false alarms in {alarmed} "
            f"runs ({dm.false_alarms_per_hour(alarms, hours * 3600):.3g} per hour)"
        )
        print(
            f"{v}: faults: {len(fv)} recoverable; detected {len(d)}; first event on the right "
            f"joint {right}, and within 50 ms {both}; alarms before the onset in {early}; "
            f"delay median {med:.1f} ms, within 50 ms {int((d <= 0.05).sum())}, worst "
            f"{d.max() * 1e3 if d.size else math.nan:.1f} ms; {above} remove more than the "
            f"threshold, of which {above_ok} detected within 50 ms on the right joint first"
        )
        table.append(
            f"| {v} | {', '.join(f'{x:.3g}' for x in h)} | {alarms} ({alarmed} of {len(hv)}) "
            f"in {hours:.2f} h | {len(d)}/{len(fv)} | {int((d <= 0.05).sum())} | {right} | "
            f"{both} | {med:.0f} ms | {above_ok} of {above} |"
        )
    print("\n".join(table))


def misses(doc: dict) -> list[str]:
    """Per residual, the recoverable faults whose lost command exceeds its threshold on the
    faulted joint but whose first event after the onset does not name that joint within
    50 ms: not detected, named later, or first on another joint; by joint (1-based) and
    by the loss's factor e (read from the case's label)."""
    lines = []
    faults = [r for r in doc["rows"] if r["joint"] is not None]
    for v, th in doc["thresholds"].items():
        kinds: dict[str, list[dict]] = {"not detected": [], "later": [], "another joint": []}
        above = [r for r in faults if r["removed"] > th[r["joint"]]]
        for r in above:
            after = [e for e in r[v] if e[0] >= r["onset"]]
            if not after:
                kinds["not detected"].append(r)
            elif r["joint"] not in after[0][1]:
                kinds["another joint"].append(r)
            elif after[0][0] - r["onset"] > 0.05:
                kinds["later"].append(r)
        missed = sum(len(k) for k in kinds.values())
        lines.append(
            f"{v}: {missed} of the {len(above)} faults above its thresholds not named within 50 ms"
        )
        for kind, rs in kinds.items():
            joints: dict[int, int] = {}
            factors: dict[str, int] = {}
            for r in rs:
                joints[r["joint"] + 1] = joints.get(r["joint"] + 1, 0) + 1
                e = r["case"].split("e = ")[1].split(" ")[0]
                factors[e] = factors.get(e, 0) + 1
            by_joint = ", ".join(f"joint {j}: {n}" for j, n in sorted(joints.items()))
            by_e = ", ".join(f"e = {e}: {n}" for e, n in sorted(factors.items()))
            lines.append(f"  {kind}: {len(rs)}" + (f" ({by_joint}; {by_e})" if rs else ""))
    return lines


def false_alarms(rows: list[dict]) -> list[str]:
    """Per residual, the healthy runs with events: how many, where, the first event's
    time and joints (1-based), and the counts by path, payload and first joint."""
    lines = []
    healthy = [r for r in rows if r["joint"] is None]
    for v in VARIANTS:
        bad = [r for r in healthy if r.get(v)]
        n = sum(len(r[v]) for r in bad)
        lines.append(f"{v}: {n} false alarms in {len(bad)} of {len(healthy)} healthy runs")
        by: dict[str, dict[str, int]] = {"path": {}, "payload": {}, "first joint": {}}
        for r in bad:
            t, joints = r[v][0]
            names = "+".join(str(j + 1) for j in joints)
            lines.append(f"  {r['case']}: {len(r[v])} event(s), the first at {t:.3f} s on {names}")
            where = r["case"].split("(")[1].split(",")
            for key, value in (("path", where[0]), ("payload", where[1]), ("first joint", names)):
                by[key][value.strip()] = by[key].get(value.strip(), 0) + 1
        levels = [r[f"{v} level"] for r in healthy if f"{v} level" in r]
        if levels:
            top = sorted(levels)[-3:]
            lines.append(
                f"  largest level held without the freeze, over the threshold: runs above 1: "
                f"{sum(x > 1 for x in levels)} of {len(levels)}; the three largest "
                + ", ".join(f"{x:.3f}" for x in top)
            )
            for r in bad:
                lines.append(f"  {r['case']}: level {r.get(f'{v} level', math.nan):.3f}")
        for key, counts in by.items():
            if counts:
                pairs = sorted(counts.items())
                lines.append(f"  by {key}: " + ", ".join(f"{k} {c}" for k, c in pairs))
    return lines


def _recoverable_faults() -> list[Case]:
    """The benchmark's test faults that the true arm can recover (its feasibility oracle)."""
    out = []
    for c in cases("panda", "faithful", "test"):
        if c.joint is None:
            continue
        rig = c.rig()
        if check_feasible(
            rig.plant, c.reference(), c.faults(), DURATION, disturbance=rig.disturbance
        ).recoverable:
            out.append(c)
    return out


#: the calibration's paths: the benchmark's training path and the development paths
CALIBRATION_PATHS = (TRAIN_PATH, 4, 5, 6)
#: its payloads: (split, index) into PAYLOADS, 1.0, 2.0 and 3.0 kg
CALIBRATION_PAYLOADS = (("train", 0), ("calibration", 0), ("calibration", 1))


def _calibration_case(i: int) -> Case:
    """Calibration run ``i`` (0-11): every path with every payload, its own spread and seed."""
    split, payload = CALIBRATION_PAYLOADS[i // len(CALIBRATION_PATHS)]
    path = CALIBRATION_PATHS[i % len(CALIBRATION_PATHS)]
    return Case("panda", "faithful", None, 1.0, 0.0, 1 + i, split, path, payload, 1 + i)


def _healthy_case(i: int, base: int = 10000) -> Case:
    return Case(
        "panda",
        "faithful",
        None,
        1.0,
        0.0,
        base + i,
        "test",
        TEST_PATHS[i % len(TEST_PATHS)],
        (i // len(TEST_PATHS)) % len(PAYLOADS["test"]),
        base + 1000 + i,
    )  # fmt: skip


def figure(path: Path, thresholds: dict, params: dict, know: frozenset, base: int = 10000) -> None:
    """|r| / h per joint, fixed against learned, on the first healthy test run and on the
    first recoverable test fault on joint 4 (the elbow)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fault = next(c for c in _recoverable_faults() if c.joint == 3)
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True, sharey=True)
    for row, case in enumerate((_healthy_case(0, base), fault)):
        res, rig = _run(case, params)
        if know:
            res = replace(res, tau_cmd=_observed_torque(res, know))
        for col, (v, th) in enumerate(thresholds.items()):
            d = diagnose(res, None, replace(th, settings=_settings(rig, v)))
            ax = axes[row, col]
            for j in range(d.residual.shape[1]):
                ax.semilogy(d.t, np.abs(d.normalised[:, j]) + 1e-4, lw=0.8, label=f"joint {j + 1}")
            ax.axhline(1.0, color="k", lw=1.0, ls="--")
            ax.axvspan(0, VARIANTS[v][2], color="0.9")
            if case.joint is not None:
                ax.axvline(case.onset, color="r", lw=1.0)
            for ev in d.events:
                ax.plot(ev.time, 1.0, "kv")
            what = (
                "healthy"
                if case.joint is None
                else f"joint 4 keeps {case.factor:g} at {case.onset:g} s"
            )
            ax.set_title(f"{v}: {what}, {len(d.events)} event(s)", fontsize=9)
            ax.set_ylim(1e-3, 1e3)
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    for ax in axes[:, 0]:
        ax.set_ylabel("|residual| / threshold")
    axes[0, 1].legend(fontsize=7, ncol=2, loc="upper right")
    fig.suptitle(
        "Faithful Panda with the benchmark's mismatch: the fixed residual and the learned "
        "innovation (grey: disarmed; red: onset; triangles: events)",
        fontsize=9,
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"figure: {path}")


if __name__ == "__main__":
    main()
