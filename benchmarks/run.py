"""ftc_pin performance benchmarks: prints a table and writes benchmarks/results.json.

    python benchmarks/run.py            # about 2 minutes on 2 cores
    python benchmarks/run.py --quick    # skips the reproduction timing

Every figure is a ratio against a baseline measured in the same run (the
machine is noisy): the controller against the Pinocchio calls it needs, the
simulator against its parts, ftc_pin against a hand-written analytic simulation
of the same law. Timings are the minimum over repeats of the mean over many
calls (timeit's recommended statistic for a noisy machine).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import tempfile
import time
import timeit
from importlib import metadata
from pathlib import Path

import numpy as np
import pinocchio as pin

from ftc_pin import (
    AdaptiveDSMC,
    DSMCGains,
    LossOfEffectiveness,
    Sinusoid,
    SinusoidalVelocityDisturbance,
    Step,
    _jit,
    load_robot,
    simulate,
)


def per_call_us(fn, number: int, repeat: int = 7) -> float:
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


# ------------------------------------------------------------------ 1. controller
def bench_controller(name: str, gravity: float | None) -> dict:
    robot = load_robot(name, gravity=gravity)
    rng = np.random.default_rng(0)
    states = [tuple(rng.uniform(-1, 1, robot.nv) for _ in range(5)) for _ in range(64)]
    m, d = robot.model, robot.model.createData()
    it = iter(range(10**9))

    def raw():
        q, v, *_ = states[next(it) % 64]
        pin.crba(m, d, q)
        pin.computeCoriolisMatrix(m, d, q, v)
        pin.computeGeneralizedGravity(m, d, q)

    out = {"robot": name, "raw_pinocchio_us": per_call_us(raw, 20000)}
    for backend in ("numba", "python"):
        if backend == "numba" and not _jit.HAVE_NUMBA:
            continue
        for law, opts in (("paper", {}), ("per_joint", {"boundary_layer": "auto"})):
            ctrl = AdaptiveDSMC(robot, DSMCGains.paper(), 1e-4, law=law, backend=backend, **opts)

            def upd(ctrl=ctrl):
                ctrl.update(*states[next(it) % 64])

            out[f"update_{law}_{backend}_us"] = per_call_us(upd, 20000)
    key = _jit.BACKEND
    out["ratio_paper"] = out[f"update_paper_{key}_us"] / out["raw_pinocchio_us"]
    return out


# ------------------------------------------------------------------ 2. simulate
def bench_simulate() -> dict:
    robot = load_robot("two_link", gravity=9.8)
    dt = 1e-4
    ctrl = AdaptiveDSMC(robot, DSMCGains.two_link_tuned(), dt)
    dist = SinusoidalVelocityDisturbance(0.2)
    steps = 20000
    simulate(robot, ctrl, Sinusoid.paper(), duration=0.01, dt=dt, disturbance=dist)  # warm-up
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        res = simulate(
            robot,
            ctrl,
            Sinusoid.paper(),
            duration=steps * dt,
            dt=dt,
            disturbance=dist,
            progress=False,
        )
        best = min(best, time.perf_counter() - t0)
    per_step = best / steps * 1e6
    # the parts, on states of that run
    m, d = robot.model, robot.model.createData()
    idx = np.linspace(0, steps, 64).astype(int)
    samples = [
        (res.q[k], res.v[k], res.q_ref[k], res.v_ref[k], res.a_ref[k], res.tau_cmd[k]) for k in idx
    ]
    it = iter(range(10**9))

    def upd():
        ctrl.update(*samples[next(it) % 64][:5])

    def aba():
        q, v, *_, tau = samples[next(it) % 64]
        pin.aba(m, d, q, v, tau)

    u = per_call_us(upd, 20000)
    a = per_call_us(aba, 20000)
    parts = u + 4 * a
    return {
        "simulate_per_step_us": per_step,
        "update_us": u,
        "aba_us": a,
        "parts_us": parts,
        "ratio": per_step / parts,
    }


# ------------------------------------------------------------------ 2b. plant stages
def bench_stages() -> dict:
    """Per-step cost of each realistic-plant stage, as a ratio to the ideal loop (same run)."""
    from ftc_pin.plant import Actuators, Sensors, franka_like

    robot = load_robot("panda")
    dt = 1e-3
    fr = franka_like()
    ref = Sinusoid(amplitude=0.1, frequency=0.5, offset=[0, -0.3, 0, -2.0, 0, 1.8, 0.8], n=7)
    steps = 3000
    variants = {
        "ideal": {},
        "actuators (franka-like)": {"actuators": fr.actuators},
        "sensors (franka-like)": {"sensors": fr.sensors},
        "actuators + sensors": {"actuators": fr.actuators, "sensors": fr.sensors},
        "ideal stages given explicitly": {"actuators": Actuators(), "sensors": Sensors()},
    }
    try:
        import mujoco  # noqa: F401

        variants["ideal loop, MuJoCo engine"] = {"engine": "mujoco"}
    except ImportError:  # an extra: the row is left out
        pass
    ctrl = AdaptiveDSMC(
        robot,
        DSMCGains.panda_1khz(),
        dt,
        law="per_joint",
        boundary_layer="auto",
        clip_to_effort=True,
    )
    q0 = ref.evaluate(0.0)[0]
    out = dict.fromkeys(variants, math.inf)
    simulate(robot, ctrl, ref, duration=0.05, dt=dt, q0=q0, progress=False)  # warm-up
    for _ in range(5):  # interleaved, so that a busy spell hits every variant alike
        for name, kw in variants.items():
            t0 = time.perf_counter()
            simulate(robot, ctrl, ref, duration=steps * dt, dt=dt, q0=q0, progress=False, **kw)
            out[name] = min(out[name], (time.perf_counter() - t0) / steps * 1e6)
    base = out["ideal"]
    return {"per_step_us": out, "ratio_to_ideal": {k: v / base for k, v in out.items()}}


# ------------------------------------------------------------------ 3. hand-written
P = (2.9, 0.76, 0.87, 3.04, 0.87)


def analytic_paper_case(
    gains: DSMCGains, dt: float, duration: float, e2: float = 0.2, t_fault: float = 10.0
):
    """What a user would write instead: the paper's two-link law, closed-form dynamics,
    plain Python floats, the same RK4 and zero-order hold as ftc_pin."""
    p1, p2, p3, p4, p5 = P
    g0 = 9.8
    l1 = l2 = float(gains.l)
    rho1, rho2, mu, beta, eps = gains.rho1, gains.rho2, gains.mu, gains.beta, gains.eps
    lam1, lam2 = gains.lambda1, gains.lambda2
    q1 = q2 = v1 = v2 = 0.0
    chi1 = chi2 = 0.0
    K = gains.K0
    xi = gains.xi0
    sin, cos, sqrt, copysign = math.sin, math.cos, math.sqrt, math.copysign
    w_ref = math.pi
    steps = int(round(duration / dt))
    out = np.empty((steps + 1, 2))
    h = dt

    def acc(q1, q2, v1, v2, u1, u2):
        c2, s2 = cos(q2), sin(q2)
        h11 = p1 + p2 + 2 * p3 * c2
        h12 = p2 + p3 * c2
        h22 = p2
        n1 = (
            -p3 * v2 * s2 * v1
            - p3 * (v1 + v2) * s2 * v2
            + p4 * g0 * cos(q1)
            + p5 * g0 * cos(q1 + q2)
        )
        n2 = p3 * v1 * s2 * v1 + p5 * g0 * cos(q1 + q2)
        b1 = u1 + 0.2 * sin(v1) - n1
        b2 = u2 + 0.2 * sin(v2) - n2
        det = h11 * h22 - h12 * h12
        return (h22 * b1 - h12 * b2) / det, (h11 * b2 - h12 * b1) / det

    for k in range(steps + 1):
        t = k * dt
        out[k, 0] = q1
        out[k, 1] = q2
        s = sin(w_ref * t)
        c = cos(w_ref * t)
        qd1, qd2 = 0.7 * s, s
        vd1, vd2 = 0.7 * w_ref * c, w_ref * c
        ad1, ad2 = -0.7 * w_ref * w_ref * s, -w_ref * w_ref * s
        ez1, ez2 = v1 - vd1, v2 - vd2
        S1 = l1 * (q1 - qd1) + ez1
        S2 = l2 * (q2 - qd2) + ez2
        J1, J2 = S1 + chi1, S2 + chi2
        cd1 = copysign(sqrt(abs(S1)), S1) * rho1 - rho2 * copysign(sqrt(abs(J1)), J1)
        cd2 = copysign(sqrt(abs(S2)), S2) * rho1 - rho2 * copysign(sqrt(abs(J2)), J2)
        f1 = l1 * ez1 + cd1 - ad1
        f2 = l2 * ez2 + cd2 - ad2
        c2, s2 = cos(q2), sin(q2)
        h11 = p1 + p2 + 2 * p3 * c2
        h12 = p2 + p3 * c2
        h22 = p2
        C11, C12 = -p3 * v2 * s2, -p3 * (v1 + v2) * s2
        C21, C22 = p3 * v1 * s2, 0.0
        G1 = p4 * g0 * cos(q1) + p5 * g0 * cos(q1 + q2)
        G2 = p5 * g0 * cos(q1 + q2)
        d1, d2 = J1 - v1, J2 - v2
        w1 = h11 * f1 + h12 * f2 + C11 * d1 + C12 * d2 - G1
        w2 = h12 * f1 + h22 * f2 + C21 * d1 + C22 * d2 - G2
        delta = max(abs(w1), abs(w2)) + K + eps
        gain = (xi - 1.0) * delta + K
        sg1 = 0.0 if J1 == 0 else copysign(1.0, J1)
        sg2 = 0.0 if J2 == 0 else copysign(1.0, J2)
        u1 = -(sg1 * gain + w1)
        u2 = -(sg2 * gain + w2)
        aJ1, aJ2 = abs(J1), abs(J2)
        sumJ = aJ1 + aJ2
        size = max(aJ1, aJ2)
        if size >= lam1:
            K = K + dt * mu * sumJ
        if size >= lam2:
            xi += dt * beta * delta * sumJ
        chi1 += dt * cd1
        chi2 += dt * cd2
        if k == steps:
            break
        if t >= t_fault:
            u2 *= e2
        a1 = acc(q1, q2, v1, v2, u1, u2)
        a2 = acc(
            q1 + 0.5 * h * v1, q2 + 0.5 * h * v2, v1 + 0.5 * h * a1[0], v2 + 0.5 * h * a1[1], u1, u2
        )
        k2v = (v1 + 0.5 * h * a1[0], v2 + 0.5 * h * a1[1])
        a3 = acc(
            q1 + 0.5 * h * k2v[0],
            q2 + 0.5 * h * k2v[1],
            v1 + 0.5 * h * a2[0],
            v2 + 0.5 * h * a2[1],
            u1,
            u2,
        )
        k3v = (v1 + 0.5 * h * a2[0], v2 + 0.5 * h * a2[1])
        a4 = acc(q1 + h * k3v[0], q2 + h * k3v[1], v1 + h * a3[0], v2 + h * a3[1], u1, u2)
        k4v = (v1 + h * a3[0], v2 + h * a3[1])
        q1 += h / 6.0 * (v1 + 2.0 * k2v[0] + 2.0 * k3v[0] + k4v[0])
        q2 += h / 6.0 * (v2 + 2.0 * k2v[1] + 2.0 * k3v[1] + k4v[1])
        v1 += h / 6.0 * (a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0])
        v2 += h / 6.0 * (a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1])
    return out


def bench_paper_case(duration: float) -> dict:
    dt = 1e-4
    gains = DSMCGains.two_link_tuned()
    robot = load_robot("two_link", gravity=9.8)
    ctrl = AdaptiveDSMC(robot, gains, dt)
    fault = [LossOfEffectiveness("joint2", schedule=Step(10.0), factor=0.2)]
    dist = SinusoidalVelocityDisturbance(0.2)
    t0 = time.perf_counter()
    res = simulate(
        robot,
        ctrl,
        Sinusoid.paper(),
        duration=duration,
        dt=dt,
        faults=fault,
        disturbance=dist,
        progress=False,
    )
    t_ftc = time.perf_counter() - t0
    t0 = time.perf_counter()
    q_hand = analytic_paper_case(gains, dt, duration)
    t_hand = time.perf_counter() - t0
    diff = np.abs(res.q - q_hand)
    first = np.flatnonzero(diff.max(axis=1) > 1e-9)
    return {
        "duration_s": duration,
        "ftc_pin_s": t_ftc,
        "hand_written_s": t_hand,
        "ratio": t_ftc / t_hand,
        "max_abs_q_difference_rad": float(diff.max()),
        "agree_to_1e-9_rad_until_s": float(res.t[first[0]]) if first.size else duration,
    }


# ------------------------------------------------------------------ 4. campaign
def bench_campaign() -> dict:
    from ftc_pin.studies.campaign import campaign_from_dict, run_campaign

    c = campaign_from_dict(
        {
            "campaign": {"name": "bench", "duration": 2.0, "dt": 1e-3},
            "robots": [
                {
                    "source": "two_link",
                    "gravity": 9.8,
                    "reference": {"kind": "paper"},
                    "start_on_reference": True,
                }
            ],
            "controllers": [
                {
                    "name": "dsmc",
                    "kind": "adaptive_dsmc",
                    "gains": "panda_1khz",
                    "options": {"law": "per_joint", "boundary_layer": "auto"},
                }
            ],
            "faults": {
                "joints": ["joint1", "joint2"],
                "factors": [0.2, 0.4, 0.6, 0.8, 1.0],
                "onsets": [0.5, 1.0],
            },
        }
    )
    out = {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            r = run_campaign(c, tmp, workers=workers, progress=False)
            wall = time.perf_counter() - t0
        out[f"workers_{workers}"] = {
            "scenarios": len(r.computed),
            "wall_s": wall,
            "scenarios_per_s": len(r.computed) / wall,
        }
    return out


# ------------------------------------------------------------------ 5. reproduce
def bench_reproduce() -> dict:
    from ftc_pin.studies.paper.reproduce import reproduce

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        rep = reproduce(tmp, progress=False)
        wall = time.perf_counter() - t0
    return {"wall_s": wall, "documented_gains_meet_table1": rep.all_claims_met("documented")}


def machine() -> dict:
    def ver(name):
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return None

    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
        "packages": {n: ver(n) for n in ("pin", "numpy", "numba", "ftc_pin", "dask")},
        "backend": _jit.BACKEND,
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
        "OPENBLAS_L2_SIZE": os.environ.get("OPENBLAS_L2_SIZE"),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the reproduction timing")
    ap.add_argument("--out", default=str(Path(__file__).with_name("results.json")))
    args = ap.parse_args()
    results: dict = {"machine": machine()}
    results["controller"] = [bench_controller("two_link", 9.8), bench_controller("panda", None)]
    results["simulate"] = bench_simulate()
    results["paper_case"] = bench_paper_case(20.0)
    results["stages"] = bench_stages()
    results["campaign"] = bench_campaign()
    if not args.quick:
        results["reproduce"] = bench_reproduce()
    Path(args.out).write_text(json.dumps(results, indent=1) + "\n")

    rows = []
    backend = _jit.BACKEND
    for c in results["controller"]:
        rows.append(
            (
                f"AdaptiveDSMC.update, {c['robot']} (paper law)",
                f"{c[f'update_paper_{backend}_us']:.2f} us",
                f"{c['raw_pinocchio_us']:.2f} us (CRBA + Coriolis + gravity)",
                f"{c['ratio_paper']:.2f}x",
                "<= 2x (stretch 1.5x)",
            )
        )
        if "update_paper_python_us" in c and _jit.HAVE_NUMBA:
            rows.append(
                (
                    "  same law, plain-Python path (no numba)",
                    f"{c['update_paper_python_us']:.2f} us",
                    "",
                    f"{c['update_paper_python_us'] / c['raw_pinocchio_us']:.2f}x",
                    "",
                )
            )
    s = results["simulate"]
    rows.append(
        (
            "simulate, per control step (two-link, RK4)",
            f"{s['simulate_per_step_us']:.2f} us",
            f"{s['parts_us']:.2f} us (update + 4 ABA)",
            f"{s['ratio']:.2f}x",
            "<= 1.5x",
        )
    )
    p = results["paper_case"]
    rows.append(
        (
            f"paper case 2, {p['duration_s']:g} s at dt = 1e-4",
            f"{p['ftc_pin_s']:.2f} s",
            f"{p['hand_written_s']:.2f} s (hand-written analytic)",
            f"{p['ratio']:.2f}x",
            "<= 1.5x",
        )
    )
    rows.append(
        (
            "  trajectory agreement",
            f"max |dq| {p['max_abs_q_difference_rad']:.2e} rad",
            f"< 1e-9 rad until t = {p['agree_to_1e-9_rad_until_s']:.2f} s",
            "",
            "",
        )
    )
    st = results["stages"]
    for k, us in st["per_step_us"].items():
        rows.append(
            (
                f"simulate Panda 1 kHz per-joint DSMC, {k}",
                f"{us:.1f} us/step",
                "ideal loop, same run",
                f"{st['ratio_to_ideal'][k]:.2f}x",
                "",
            )
        )
    for k, v in results["campaign"].items():
        rows.append(
            (
                f"campaign throughput, {k.replace('_', ' ')}",
                f"{v['scenarios_per_s']:.2f} scenarios/s",
                f"{v['scenarios']} in {v['wall_s']:.1f} s",
                "",
                "",
            )
        )
    if "reproduce" in results:
        r = results["reproduce"]
        rows.append(
            ("ftc-pin reproduce (8 runs, figures)", f"{r['wall_s']:.1f} s", "", "", "< 60 s")
        )
    widths = [max(len(str(r[i])) for r in rows) for i in range(5)]
    head = ("measure", "ftc_pin", "baseline", "ratio", "target")
    widths = [max(w, len(h)) for w, h in zip(widths, head)]
    print(" | ".join(h.ljust(w) for h, w in zip(head, widths)))
    print("-+-".join("-" * w for w in widths))
    for r in rows:
        print(" | ".join(str(x).ljust(w) for x, w in zip(r, widths)))
    m = results["machine"]
    print(
        f"\npython {m['python']}, {m['cpus']} cpus, pin {m['packages']['pin']}, numpy "
        f"{m['packages']['numpy']}, numba {m['packages']['numba']}; OPENBLAS_CORETYPE="
        f"{m['OPENBLAS_CORETYPE']}, OPENBLAS_L2_SIZE={m['OPENBLAS_L2_SIZE']}"
    )
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
