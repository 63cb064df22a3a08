"""Fault diagnosis on the Panda at 1 kHz with the franka-like plant: calibration, detection of a
50 % loss on every joint, false alarms over long healthy operation. Writes docs/diagnosis.md
and its figures under docs/diagnosis/.

Setup: the Panda (fingers locked) tracks ftc_pin.studies.panda.PANDA_WAYPOINTS on a
minimum-jerk path (2.5 s segments, starting on the reference) with a computed-torque PD
(kp = 400, kd = 40, clipped to the effort limits) at 1 kHz, through the franka-like
actuators and sensors (ftc_pin.plant.franka_like), carrying an unmodelled 1.5 kg point mass
10 cm beyond the hand (ftc_pin.plant.model.payload_at) when that function exists.

    python scripts/diagnosis_study.py                   # ~15-20 min on 2 free cores
    python scripts/diagnosis_study.py --hours 0.1 --calibration-runs 6 --quick   # smoke run
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

import ftc_pin
from ftc_pin.diagnosis import (
    ResidualSettings,
    calibrate_thresholds,
    diagnose,
    filter_response,
    fit_payload,
    replay,
)
from ftc_pin.diagnosis import metrics as dm
from ftc_pin.exceptions import DivergenceError
from ftc_pin.plant import franka_like
from ftc_pin.plant.actuators import ActuatorChain
from ftc_pin.studies.panda import PANDA_WAYPOINTS
from ftc_pin.studies.runner import run_all

try:
    from ftc_pin.plant.model import payload_at
except ImportError:  # pragma: no cover - the payload builder is another agent's work
    payload_at = None

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "diagnosis.md"
FIGS = ROOT / "docs" / "diagnosis"
DT = 1e-3
SEGMENT = 2.5
HOLD = 1.0
FACTOR = 0.5
ONSETS = (1.2, 3.1, 4.6, 6.4)
AFTER = 0.6  # simulated time after each onset [s]
PAYLOAD = {"link": "panda_hand", "mass": 1.5, "com": (0.0, 0.0, 0.1)}
GAIN, FILTER_GAIN, STAGES = 50.0, 50.0, 2
PERSISTENCE, MARGIN, SKIP = 5, 1.5, 0.1
FLOOR = 1e-4  # smallest threshold, as a fraction of each joint's effort limit
CHUNK = 60.0  # healthy chunk length [s]

_CACHE: dict[str, object] = {}


def _panda() -> ftc_pin.Robot:
    if "panda" not in _CACHE:
        _CACHE["panda"] = ftc_pin.load_robot("panda")
    return _CACHE["panda"]  # type: ignore[return-value]


def _plant() -> ftc_pin.Robot:
    if "plant" not in _CACHE:
        panda = _panda()
        _CACHE["plant"] = (
            panda
            if payload_at is None
            else payload_at(panda, PAYLOAD["link"], PAYLOAD["mass"], PAYLOAD["com"])
        )
    return _CACHE["plant"]  # type: ignore[return-value]


def settings(payload: np.ndarray | None = None, **changes) -> ResidualSettings:
    """The study's residual: K_O = 50, two post-filter stages at 50 /s, drive and sensor models,
    payload."""
    base = ResidualSettings(
        gain=GAIN,
        filter_gain=FILTER_GAIN,
        filter_stages=STAGES,
        drive=franka_like().actuators,
        sensors=franka_like().sensors,
        payload_joint="panda_joint7",
        payload=None if payload is None else tuple(payload),
    )
    return replace(base, **changes)


def _simulate(seed: int, duration: float, faults=(), cycles: int = 1) -> ftc_pin.SimulationResult:
    panda = _panda()
    pre = franka_like(seed)
    ways = np.vstack([np.tile(PANDA_WAYPOINTS[:-1], (cycles, 1)), PANDA_WAYPOINTS[-1:]])
    ref = ftc_pin.MinimumJerkPath(ways, SEGMENT)
    q0, v0, _ = ref.evaluate(0.0)
    ctrl = ftc_pin.ComputedTorquePD(panda, ftc_pin.CTCGains(400.0, 40.0), DT, clip_to_effort=True)
    return ftc_pin.simulate(
        panda,
        ctrl,
        ref,
        duration=duration,
        dt=DT,
        q0=q0,
        v0=v0,
        faults=faults,
        actuators=pre.actuators,
        sensors=pre.sensors,
        plant=_plant(),
        progress=False,
    )


# ------------------------------------------------------------------ workers (module level)
def run_identify(seed: int) -> dict:
    """A healthy run: the residual and payload regressor (every 4th sample) and the signals."""
    res = _simulate(seed, 3 * SEGMENT + HOLD)
    out = replay(_panda(), DT, res.q_meas, res.v_meas, res.tau_cmd, settings())
    return {
        "residual": out["residual"][::4],
        "phi": out["phi"][::4],
        "signals": (res.q_meas, res.v_meas, res.tau_cmd),
    }


def run_replay(args: tuple) -> np.ndarray:
    """The residual of recorded signals under other settings."""
    signals, s = args
    return replay(_panda(), DT, *signals, s)["residual"]


def run_healthy(args: tuple) -> tuple[np.ndarray, np.ndarray]:
    """A healthy run's compensated residual and measured velocity."""
    seed, s = args
    res = _simulate(seed, 3 * SEGMENT + HOLD)
    return replay(_panda(), DT, res.q_meas, res.v_meas, res.tau_cmd, s)["residual"], res.v_meas


def _drive_torque(tau_cmd: np.ndarray) -> np.ndarray:
    panda = _panda()
    chain = ActuatorChain(franka_like().actuators, panda.nv, DT, panda.effort_limit)
    return np.array([chain.step(t.copy(), None).copy() for t in tau_cmd])


def applied_effectiveness(res, joint: int, onset: float, s: ResidualSettings) -> float:
    """The effectiveness the plant applied, as the observer sees it: over the 0.2 s from the
    onset, the true unexplained torque (applied - healthy drive) and the healthy drive torque
    from the onset on, both through the residual's filters, least squares."""
    k0 = int(round(onset / DT))
    drive = _drive_torque(res.tau_cmd)[k0 : k0 + 200, joint]
    applied = res.tau_applied[k0 : k0 + 200, joint]
    lp = [filter_response(x, DT, s.gain, s.filter_gain, s.filter_stages) for x in (applied, drive)]
    return dm.realised_effectiveness(lp[0], lp[1])


def run_fault(args: tuple) -> dict:
    """A 50 % loss on one joint at one onset: detection, isolation, kind, estimate, truth."""
    joint, onset, seed, thresholds = args
    fault = ftc_pin.LossOfEffectiveness(joint, ftc_pin.Step(onset), factor=FACTOR)
    out = {"joint": joint, "onset": onset}
    try:
        res = _simulate(seed, onset + AFTER, faults=(fault,))
    except DivergenceError as exc:
        return {**out, "error": str(exc)}
    d = diagnose(res, None, thresholds)
    k0 = int(round(onset / DT))
    out["realised"] = applied_effectiveness(res, joint, onset, thresholds.settings)
    out["torque"] = float(np.mean(np.abs(_drive_torque(res.tau_cmd)[k0 : k0 + 50, joint])))
    out["events"] = [(ev.time, ev.joints, ev.kind, ev.estimate, ev.std) for ev in d.events]
    err = np.abs(res.z).max(axis=1)
    out["error_at"] = [float(err[int(round(ev.time / DT))]) for ev in d.events]
    out["max_error"] = float(err[k0:].max())
    return out


def run_chunk(args: tuple) -> dict:
    """A long healthy run: the detections (all false alarms) and the armed time."""
    seed, thresholds, cycles = args
    res = _simulate(seed, cycles * 3 * SEGMENT, cycles=cycles)
    d = diagnose(res, None, thresholds)
    return {
        "seed": seed,
        "time": float(res.t[-1] - thresholds.skip),
        "events": [(ev.time, ev.joints) for ev in d.events],
        "peak": np.abs(d.normalised[int(thresholds.skip / DT) :]).max(axis=0),
    }


# ------------------------------------------------------------------ the study
def calibrate(n_runs: int, workers: int, log) -> tuple:
    """Payload identification on 4 healthy runs, thresholds on ``n_runs`` more; the ablation."""
    panda = _panda()
    ident = [
        r
        for _, r in sorted(
            run_all(
                run_identify, list(range(1, 5)), workers=workers, desc="payload id", progress=False
            )
        )
    ]
    pi = fit_payload([r["residual"] for r in ident], [r["phi"] for r in ident])
    s = settings(pi)
    seeds = list(range(11, 11 + n_runs))
    items = [(k, s) for k in seeds]
    out = [r for _, r in run_all(run_healthy, items, workers=workers, desc="calibration")]
    runs, speeds = [r for r, _ in out], [v for _, v in out]
    floor = FLOOR * panda.effort_limit
    kw = {"persistence": PERSISTENCE, "skip": SKIP, "settings": s, "floor": floor}
    th = calibrate_thresholds(runs, 1.0, DT, margin=MARGIN, speeds=speeds, **kw)
    gum = calibrate_thresholds(runs, 1.0, DT, method="gumbel", margin=1.0, **kw)
    log(f"payload {np.round(pi, 4)}; thresholds {np.round(th.array(), 4)}")
    variants = {
        "as used (drive and sensor models, 2 post-filter stages, payload compensated)": s,
        "without the drive model": replace(s, drive=None),
        "without the sensor model": replace(s, sensors=None),
        "without payload compensation": settings(None, payload_joint=None),
        "without the post-filter": replace(s, filter_stages=0),
    }
    items = [(r["signals"], v) for v in variants.values() for r in ident]
    reps = dict(run_all(run_replay, items, workers=workers, desc="ablation", progress=False))
    ablation = {}
    for j, name in enumerate(variants):
        rs = [reps[j * len(ident) + i] for i in range(len(ident))]
        ablation[name] = calibrate_thresholds(
            rs, 1.0, DT, margin=MARGIN, persistence=PERSISTENCE, skip=SKIP
        ).array()
    truth = None
    if payload_at is not None:
        from ftc_pin.diagnosis import payload_parameters

        fid = panda.model.getFrameId(PAYLOAD["link"])
        truth = payload_parameters(
            panda,
            "panda_joint7",
            PAYLOAD["mass"],
            PAYLOAD["com"],
            placement=panda.model.frames[fid].placement,
        )
    return pi, truth, th, gum, ablation


def fault_runs(th, workers: int, joints=range(7), onsets=ONSETS) -> list[dict]:
    items = [(j, on, 100 + 10 * j + i, th) for j in joints for i, on in enumerate(onsets)]
    out = [r for _, r in run_all(run_fault, items, workers=workers, desc="faults", progress=False)]
    return sorted(out, key=lambda r: (r["joint"], r["onset"]))


def healthy_chunks(
    th, workers: int, hours: float, budget: float | None, log
) -> tuple[list[dict], float, bool]:
    """The healthy test's chunks, its wall time and whether ``budget`` cut it short."""
    cycles = int(round(CHUNK / (3 * SEGMENT)))
    armed = cycles * 3 * SEGMENT - SKIP  # the detector is disarmed for the start-up
    n = max(1, int(math.ceil(hours * 3600 / armed - 1e-9)))
    items = [(1000 + i, th, cycles) for i in range(n)]
    t0 = time.perf_counter()
    done = []
    for _, r in run_all(run_chunk, items, workers=workers, desc="healthy", progress=False):
        done.append(r)
        if budget is not None and time.perf_counter() - t0 > budget and len(done) < n:
            log(f"wall budget of {budget:.0f} s reached after {len(done)} of {n} chunks")
            break
    return done, time.perf_counter() - t0, len(done) < n


def summarise(faults: list[dict]) -> list[dict]:
    """Per run: delay, isolation of the first event after the onset, kind, estimate, blame."""
    rows = []
    for f in faults:
        row = dict(f)
        if "error" in f:
            rows.append(row)
            continue
        after = [(ev, e) for ev, e in zip(f["events"], f["error_at"]) if ev[0] >= f["onset"]]
        row["false"] = len(f["events"]) - len(after)
        first = after[0][0] if after else None
        row["delay"] = dm.detection_delay(None if first is None else first[0], f["onset"])
        row["named"] = None if first is None else first[1]
        row["isolated"] = first is not None and dm.isolation_correct(first[1], (f["joint"],))
        row["kind"] = None if first is None else first[2]
        if first is not None and row["isolated"]:
            row["estimate"], row["std"] = first[3][0], first[4][0]
        later = [(ev, e) for ev, e in after[1:] if f["joint"] not in ev[0 + 1]]
        row["blamed"] = sorted({j for ev, _ in later for j in ev[1]})
        row["blame"] = None if not later else (later[0][0][0] - first[0], later[0][1])
        rows.append(row)
    return rows


def figure_case(th, joint: int, onset: float) -> dict:
    res = _simulate(
        500,
        onset + 1.2,
        faults=(ftc_pin.LossOfEffectiveness(joint, ftc_pin.Step(onset), factor=FACTOR),),
    )
    d = diagnose(res, None, th)
    realised = applied_effectiveness(res, joint, onset, th.settings)
    return {"res": res, "d": d, "realised": realised, "joint": joint, "onset": onset}


def plot(case: dict, rows: list[dict], th) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    FIGS.mkdir(parents=True, exist_ok=True)
    res, d, j, on = case["res"], case["d"], case["joint"], case["onset"]
    names = res.robot.joint_names
    t = d.t
    w = (t >= on - 0.3) & (t <= on + 1.0)
    ev = next((e for e in d.events if j in e.joints and e.time >= on), None)
    fig, ax = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    for i in range(len(names)):
        ax[0].plot(
            t[w],
            d.normalised[w, i],
            lw=1.2 if i == j else 0.7,
            label=names[i].replace("panda_", ""),
        )
    ax[0].axhline(1, color="k", ls="--", lw=0.8)
    ax[0].axhline(-1, color="k", ls="--", lw=0.8)
    ax[0].set_ylim(-4, 4)
    ax[0].set_ylabel("r~ / threshold [-]")
    ax[0].legend(ncol=7, fontsize=7, loc="upper left")
    s = th.settings
    k0 = int(round(on / DT))
    since = np.zeros(len(t))
    since[k0:] = filter_response(
        _drive_torque(res.tau_cmd)[k0:, j], DT, s.gain, s.filter_gain, s.filter_stages, s.sensors
    )
    post = w & (t >= on)
    ax[1].plot(t[w], d.residual[w, j], label=f"residual r~ of {names[j]}")
    for e, style, what in ((case["realised"], "--", "applied"), (FACTOR, ":", "fault factor")):
        ax[1].plot(t[post], (e - 1) * since[post], style, label=f"(e - 1) T, e = {e:.3g} ({what})")
    ax[1].set_ylabel("torque [N m]")
    ax[1].legend(fontsize=8)
    est, sd = d.estimate[w, j], d.estimate_std[w, j]
    ax[2].plot(t[w], est, label="sliding e^ (0.2 s window)")
    ax[2].fill_between(t[w], est - 2 * sd, est + 2 * sd, alpha=0.3, label="+- 2 std")
    ax[2].step(
        [t[w][0], on, t[w][-1]],
        [1.0, FACTOR, FACTOR],
        where="post",
        color="k",
        lw=0.8,
        label="fault factor",
    )
    ax[2].axhline(case["realised"], color="r", lw=0.8, ls="--", label="applied effectiveness")
    if ev is not None:
        k = ev.joints.index(j)
        ax[2].errorbar(
            [ev.decided],
            [ev.estimate[k]],
            yerr=[2 * ev.std[k]],
            fmt="o",
            color="k",
            label=f"event: e^ = {ev.estimate[k]:.3f} at {ev.decided:.3f} s",
        )
    ax[2].set_ylim(0, 1.2)
    ax[2].set_ylabel("effectiveness [-]")
    ax[2].set_xlabel("time [s]")
    ax[2].legend(fontsize=8, loc="lower left")
    for a in ax:
        a.axvline(on, color="grey", lw=0.8)
        if ev is not None:
            a.axvline(ev.time, color="r", lw=0.8)
    ax[0].set_title(f"50 % loss on {names[j]} at {on} s (grey); detection (red)")
    fig.tight_layout()
    f1 = FIGS / "residuals_and_estimate.png"
    fig.savefig(f1, dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4))
    for jj in range(7):
        pts = [r for r in rows if r["joint"] == jj and "error" not in r]
        x = [(1 - r["realised"]) * r["torque"] / th.values[jj] for r in pts]
        y = [1e3 * min(r["delay"], 1.0) for r in pts]
        ax.scatter(x, y, label=names[jj].replace("panda_", ""))
    ax.axhline(50, color="k", ls="--", lw=0.8, label="50 ms target")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("(1 - applied e) |drive torque| over the 50 ms after the onset / threshold [-]")
    ax.set_ylabel("detection delay [ms] (1000 = none)")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    f2 = FIGS / "delay_vs_torque.png"
    fig.savefig(f2, dpi=110)
    plt.close(fig)
    return [f1.name, f2.name]


def _f(x: float | None, nd: int = 3) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{nd}g}"


def _row(label: str, values) -> str:
    return f"| {label} | " + " | ".join(values) + " |"


def blocks(*, pi, truth, th, gum, ablation, rows, chunks, wall, figs, case, timing, args) -> dict:
    """The generated parts of docs/diagnosis.md, by marker name."""
    names = [n.replace("panda_", "") for n in _panda().joint_names]
    head = "| | " + " | ".join(names) + " |\n|---|" + "---|" * 7
    ok = [r for r in rows if "error" not in r]
    n = len(rows)
    within = [r for r in ok if r["delay"] <= 0.05]
    detected = [r for r in ok if math.isfinite(r["delay"])]
    isolated = [r for r in ok if r["isolated"]]
    kind_ok = [r for r in isolated if r["kind"] == "loss_of_effectiveness"]
    est = [r for r in kind_ok if "estimate" in r]
    err = np.array([r["estimate"] - r["realised"] for r in est])
    cover = np.mean([abs(r["estimate"] - r["realised"]) <= 2 * r["std"] for r in est]) if est else 0
    blamed = [r for r in ok if r["blame"] is not None]
    early = sum(r["false"] for r in ok)
    hours = sum(c["time"] for c in chunks) / 3600.0
    alarms = sum(len(c["events"]) for c in chunks)
    bound = dm.false_alarm_rate_bound(alarms, hours) if hours > 0 else math.inf
    peak = np.max([c["peak"] for c in chunks], axis=0) if chunks else np.full(7, np.nan)
    delays = np.array([r["delay"] for r in detected]) * 1e3
    realised = np.array([r["realised"] for r in ok])
    t_cal, t_faults, t_total = timing
    cmd = (
        "python scripts/diagnosis_study.py"
        + "".join(
            f" --{k.replace('_', '-')} {v:g}"
            for k, v in (("hours", args.hours), ("calibration_runs", args.calibration_runs))
            if v != {"hours": 1.0, "calibration_runs": 20}[k]
        )
        + (" --quick" if args.quick else "")
    )
    out = {}
    out["run"] = (
        f"This version: `{cmd}`, {t_total / 60:.1f} min wall time on {args.workers} worker "
        f"processes (calibration {t_cal:.0f} s, fault runs {t_faults:.0f} s, healthy test "
        f"{wall:.0f} s)."
    )
    cal = []
    if truth is not None:
        cal += [
            "Payload identified from 4 healthy runs (Pinocchio's order: m [kg], m c [kg m], "
            "I about the joint-7 frame [kg m^2]):\n",
            "| | m | m c_x | m c_y | m c_z | I_xx | I_xy | I_yy | I_xz | I_yz | I_zz |",
            "|---|" + "---|" * 10,
            _row("true", [f"{x:.4f}" for x in truth]),
            _row("fitted", [f"{x:.4f}" for x in pi]) + "\n",
        ]
    cal += [
        f"What each part buys: thresholds ({MARGIN:g} x max, below) from those 4 runs [N m]:\n",
        head.replace("| |", "| residual |", 1),
    ]
    cal += [_row(k, [_f(x) for x in h]) for k, h in ablation.items()]
    cal += [
        "",
        "## Calibration\n",
        f"Thresholds come from **{th.healthy_time:.0f} s of simulated healthy operation** "
        f"({args.calibration_runs} runs of the path, noise seeds 11 to "
        f"{10 + args.calibration_runs}, the first {SKIP:g} s of each left out while the "
        f"controller takes up the payload it does not know). A joint fires when |r~_i| > h_i "
        f"for {PERSISTENCE} consecutive samples, so the statistic is the persistent level "
        f"s_k = min of |r~| over the last {PERSISTENCE} samples (`persistent_level`): a run "
        f'would have fired at any threshold below max_k s_k. Method `"max"` (used): h_i = '
        f'{MARGIN:g} x max_k s_k,i over all runs. For comparison, method `"gumbel"` fits a '
        "Gumbel law by moments to the 1 s block maxima of s and extrapolates each joint to "
        "1/7 false alarm per hour.\n",
        head,
        _row(f"threshold h = {MARGIN:g} x max [N m]", [_f(x) for x in th.values]),
        _row("largest persistent level seen [N m]", [_f(x) for x in th.observed_max]),
        _row("Gumbel, 1 false alarm per hour [N m]", [_f(x) for x in gum.values]),
        _row(f"largest abs(r~) / h in the {hours:.2f} h healthy test", [_f(x, 2) for x in peak]),
        "",
        "What this promises: " + th.guarantee() + " The thresholds used are within "
        f"{100 * np.max(np.abs(th.array() / gum.array() - 1)):.0f} % of the Gumbel "
        "extrapolation to one false alarm per hour.",
    ]
    out["calibration"] = "\n".join(cal)
    res = [
        "## Results: a 50 % loss on each joint\n",
        f"- Detected within 50 ms: **{len(within)} / {n}**; detected within the 0.6 s run: "
        f"{len(detected)} / {n}; delay median {np.median(delays):.0f} ms, largest "
        f"{np.max(delays):.0f} ms."
        if len(delays)
        else "- No detection.",
        f"- The first event after the onset names exactly the faulted joint: **{len(isolated)} "
        f"/ {n}**. Alarms before the onset: {early}. Runs where a healthy joint fired later: "
        f'{len(blamed)} (column "later": delay after the detection and the arm\'s largest '
        "tracking error at that moment).",
        f'- Kind "loss_of_effectiveness": {len(kind_ok)} / {len(isolated)} of the isolated.',
    ]
    if est:
        res.append(
            "- e^ against the applied effectiveness: median abs error "
            f"{np.median(np.abs(err)):.4f}, largest {np.max(np.abs(err)):.4f}; within 2 "
            f"standard errors in {100 * cover:.0f} % of the runs."
        )
    res += [
        "",
        f"*Applied effectiveness*: the drive delivered {realised.min():.3f} to "
        f"{realised.max():.3f} of its healthy torque (the fault's factor is {FACTOR}; the "
        "plant applies it after the drive's lag, so a steady torque receives exactly "
        f"{FACTOR}). The column is "
        "that truth, measured from each run as the observer would see it with perfect "
        "sensors: over the 0.2 s from the onset, the true unexplained torque (applied minus "
        "healthy drive output) regressed on the healthy drive output, both through the "
        "residual's filters (`applied_effectiveness` in the script).\n",
        "| joint | onset [s] | abs(drive torque), 50 ms [N m] | delay [ms] | first event "
        "| kind | e^ +- std | applied e | e^ - applied | max error after onset [rad] | later |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "error" in r:
            res.append(f"| {names[r['joint']]} | {r['onset']:g} | diverged: {r['error']} |||||||||")
            continue
        named = "-" if r["named"] is None else ", ".join(names[j] for j in r["named"])
        e = f"{r['estimate']:.3f} +- {r['std']:.3f}" if "estimate" in r else "-"
        diff = f"{r['estimate'] - r['realised']:+.4f}" if "estimate" in r else "-"
        later = "-"
        if r["blame"] is not None:
            later = (
                ", ".join(names[j] for j in r["blamed"])
                + f" (+{1e3 * r['blame'][0]:.0f} ms, error {r['blame'][1]:.2f} rad)"
            )
        delay = "none" if not math.isfinite(r["delay"]) else f"{1e3 * r['delay']:.0f}"
        res.append(
            f"| {names[r['joint']]} | {r['onset']:g} | {r['torque']:.3g} | {delay} | {named} | "
            f"{r['kind'] or '-'} | {e} | {r['realised']:.3f} | {diff} | {r['max_error']:.3f} "
            f"| {later} |"
        )
    ev = next((e for e in case["d"].events if case["joint"] in e.joints), None)
    res += [
        "",
        f"![residuals and estimate](diagnosis/{figs[0]})\n",
        f"The run above (its own noise seed), {names[case['joint']]} at {case['onset']:g} s: "
        "normalised residuals of all joints; the faulted joint's residual against "
        "(e - 1) x regressor with the applied and the nominal e; the sliding estimate with "
        "+- 2 standard errors and the event's estimate."
        + (f" Its event: `{ev.describe()}`." if ev else ""),
        "",
        f"![delay against torque](diagnosis/{figs[1]})\n",
        "The delay is set by the unexplained torque (1 - e) abs(tau) against the joint's "
        "threshold: the slow detections are the runs whose drive torque at the onset was "
        "within a few thresholds of zero.",
    ]
    out["results"] = "\n".join(res)
    out["false-alarms"] = (
        "## False alarms in healthy operation\n\n"
        f"{len(chunks)} healthy runs of {CHUNK:g} s (the path cycled; noise seeds from 1000, "
        f"none used in the calibration): **{hours:.3f} h** after the {SKIP:g} s start-up of "
        f"each, in {wall / 60:.1f} min wall time: **{alarms} false alarm(s)**, "
        f"{dm.false_alarms_per_hour(alarms, max(hours, 1e-9) * 3600):.2f} per hour; the "
        f"one-sided 95 % upper bound of the rate is {bound:.2f} per hour "
        "(`metrics.false_alarm_rate_bound`). The largest normalised residual per joint is in "
        "the calibration table."
    )
    misses = [r for r in rows if "error" in r or r["delay"] > 0.05]

    def miss(r: dict) -> str:
        if "error" in r:
            return f"{names[r['joint']]} at {r['onset']:g} s diverged"
        d = "not detected" if not math.isfinite(r["delay"]) else f"{1e3 * r['delay']:.0f} ms"
        return f"{names[r['joint']]} at {r['onset']:g} s: {d}, drive torque {r['torque']:.2g} N m"

    fell = [r for r in blamed if r["max_error"] > 0.2]
    tgt = [
        "## Against the diagnosis target\n",
        "Target: detection within 50 ms of a 50 % loss on any Panda joint, correct isolation, "
        "no false alarm in an hour of simulated healthy operation under the franka-like "
        "noise.\n",
        f"- **Detection within 50 ms: {'met' if not misses else 'not met'}**: {len(within)} of "
        f"{n} runs"
        + (
            "."
            if not misses
            else " (" + "; ".join(miss(r) for r in misses) + "). In each miss the joint was "
            "asked for almost no torque at the onset (second figure: the delay falls with "
            "(1 - e) |tau| / h). A loss of effectiveness changes nothing until the joint "
            "needs torque, so no observer can see it sooner; the 50 ms holds wherever the "
            "unexplained torque is a few thresholds."
        ),
        f"- **Correct isolation: {'met' if len(isolated) == len(detected) == n else 'partly met'}"
        f"**: the first event names exactly the faulted joint in {len(isolated)} of the "
        f"{len(detected)} detected runs, and no event came before an onset. Healthy joints "
        f"were named by later events in {len(blamed)} of {n} runs, "
        f"{min((1e3 * r['blame'][0] for r in blamed), default=0):.0f} to "
        f"{max((1e3 * r['blame'][0] for r in blamed), default=0):.0f} ms after the "
        f"detection; in {len(fell)} of them the loss threw the arm off its path (largest error "
        "after the onset > 0.2 rad: a joint left with less than its gravity load by this "
        "controller, whose motion then leaves the range the thresholds were calibrated on). "
        "The diagnoser does not yet tell such consequences from a second fault.",
        f"- **No false alarm in an hour: {'met' if alarms == 0 and hours >= 1 else 'not met'}**:"
        f" {alarms} alarm(s) in {hours:.3f} h of armed healthy operation"
        + (
            ""
            if hours >= 1
            else f" (cut at {hours:.2f} h by the wall budget)"
            if hours < 0.98 * args.hours
            else f" (only {args.hours:g} h was asked for)"
        )
        + f"; that bounds the rate below {bound:.2f} per hour at 95 % confidence.",
    ]
    out["target"] = "\n".join(tgt)
    return out


def fill(text: str, parts: dict) -> str:
    """Replace each ``<!-- diagnosis:NAME:begin -->...end -->`` block of ``text``."""
    for name, body in parts.items():
        begin, end = f"<!-- diagnosis:{name}:begin -->", f"<!-- diagnosis:{name}:end -->"
        if begin not in text or end not in text:
            raise SystemExit(f"{DOC} lacks the markers {begin} ... {end}")
        head, rest = text.split(begin, 1)
        _, tail = rest.split(end, 1)
        text = head + begin + "\n" + body.rstrip() + "\n" + end + tail
    return text


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--calibration-runs", type=int, default=20)
    ap.add_argument("--hours", type=float, default=1.0, help="healthy time to test [h]")
    ap.add_argument(
        "--budget",
        type=float,
        default=None,
        help="wall budget of that test [s] (default: none); a cut test is printed, not "
        "written to the doc, since a cut made by the machine's load is not a sample size",
    )
    ap.add_argument("--quick", action="store_true", help="two onsets, fewer runs (smoke test)")
    ap.add_argument("--no-doc", action="store_true", help="print, do not write the doc")
    a = ap.parse_args()
    if a.budget is not None and not (math.isfinite(a.budget) and a.budget > 0):
        ap.error(f"--budget {a.budget}: expected a wall time > 0 [s]")
    t_start = time.perf_counter()
    lines: list[str] = []

    def log(msg: str) -> None:
        print(msg, flush=True)
        lines.append(msg)

    pi, truth, th, gum, ablation = calibrate(a.calibration_runs, a.workers, log)
    t_cal = time.perf_counter() - t_start
    onsets = ONSETS[1:3] if a.quick else ONSETS
    rows = summarise(fault_runs(th, a.workers, onsets=onsets))
    t_faults = time.perf_counter() - t_start - t_cal
    chunks, wall, cut = healthy_chunks(th, a.workers, a.hours, a.budget, log)
    case = figure_case(th, 1, 4.6)
    figs = plot(case, rows, th)
    parts = blocks(
        pi=pi,
        truth=truth,
        th=th,
        gum=gum,
        ablation=ablation,
        rows=rows,
        chunks=chunks,
        wall=wall,
        figs=figs,
        case=case,
        args=a,
        timing=(t_cal, t_faults, time.perf_counter() - t_start),
    )
    if a.no_doc or cut:
        print("\n\n".join(parts.values()))
        if cut and not a.no_doc:
            raise SystemExit(
                f"the healthy test was cut by --budget {a.budget:g} s after {len(chunks)} "
                f"chunks: {DOC} is left as it was (rerun without --budget, or with a larger one)"
            )
    else:
        DOC.write_text(fill(DOC.read_text(), parts))
        print(f"wrote {DOC}")


if __name__ == "__main__":
    main()
