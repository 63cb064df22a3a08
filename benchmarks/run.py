"""ftc_pin's performance against its targets: prints a table and writes benchmarks/results.json.

    python benchmarks/run.py            # about 25 minutes on 2 cores (the studies: 15)
    python benchmarks/run.py --quick    # the loops, the paper case, reproduce (about 4)

Every figure is set against a baseline timed in the same run (the machine is
noisy); the loops are interleaved with their baselines and each keeps the fastest
of three runs (a run's time includes building it, about 1 % of 3000 periods); the
paper case, reproduce and the studies are timed once each:

1. **Closed loops, per control period**, against the raw Pinocchio calls they need
   (one shared dynamics tick, crba + computeCoriolisMatrix + computeGeneralizedGravity
   + computeMinverse on the controller's model, plus four ABA calls of RK4 on the
   plant) timed on the run's own states: the robot-faithful Panda (the benchmark's
   plant: libfranka's drive and sensors, its rules, identified friction, and its
   tuned-family DSMC per joint with the momentum observer, on a slower path that
   stays within the speed limits) and the realistic Panda (per-joint DSMC with
   the momentum observer, the franka-like drive and sensors, a 1.5 kg unmodelled
   payload, the 0.2 sin(q') disturbance, a loss of effectiveness) within 2.5x; the
   ideal loop (per-joint DSMC) within 1.5x; the ideal loop on the MuJoCo engine
   within 1.5x of ``mj_step`` plus the controller. The realistic and ideal loops
   and the paper case also run with the compiled plant step off
   (``ftc_pin.plant.native``), for its share.
2. **The paper case** (two-link, 20 s at 1e-4 s) within 1.5x of a hand-written
   simulation of the same law (``hand_written.py``), and ``ftc-pin reproduce``
   under 20 s.
3. **The studies on two cores** (``studies.py``): tune, benchmark, campaign; two
   workers at least 1.9x one.
4. **Nothing changes a result**: the realistic run with numba and as plain Python
   (``NUMBA_DISABLE_JIT=1``), with the compiled plant step and without, and with the
   engine's fused path and its general path, bit for bit; the studies' numbers on one
   and two workers.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
import timeit
from importlib import metadata
from pathlib import Path

import numpy as np
import pinocchio as pin
from hand_written import analytic_paper_case
from studies import bench_studies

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
from ftc_pin.active import ObserverCompensated
from ftc_pin.disturbances import SigmoidFriction
from ftc_pin.plant import franka_like, native, payload_at
from ftc_pin.plant.engine import PinocchioEngine
from ftc_pin.plant.stages.lag import lag
from ftc_pin.references import MinimumJerkPath
from ftc_pin.studies.benchmark.families import family
from ftc_pin.studies.panda import PANDA_WAYPOINTS
from ftc_pin.studies.rigs import build_rig

DT = 1e-3
STEPS = 3000


def per_call_us(fn, number: int, repeat: int = 5) -> float:
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


# ------------------------------------------------------------------ 1. closed loops
def _panda_runs():
    panda = load_robot("panda")
    plant = payload_at(panda, "panda_link7", 1.5, com=(0, 0, 0.05))
    pre = franka_like(seed=0)
    ref = MinimumJerkPath(PANDA_WAYPOINTS, 1.0)
    slow_ref = MinimumJerkPath(PANDA_WAYPOINTS, 2.0)
    q0, v0, _ = ref.evaluate(0.0)
    common = dict(duration=STEPS * DT, dt=DT, q0=q0, v0=v0, progress=False)

    def dsmc():
        return AdaptiveDSMC.for_robot(panda, DT, law="per_joint")

    def realistic(engine="pinocchio"):
        ctrl = ObserverCompensated(dsmc(), 30.0, drive=pre.actuators)
        return simulate(
            panda,
            ctrl,
            ref,
            plant=plant,
            actuators=pre.actuators,
            sensors=pre.sensors,
            disturbance=SinusoidalVelocityDisturbance(0.2),
            faults=[LossOfEffectiveness("panda_joint2", schedule=Step(1.0), factor=0.7)],
            engine=engine,
            **common,
        )

    def general():  # the same run on the engine's general (unfused) path
        eng = PinocchioEngine(plant, SinusoidalVelocityDisturbance(0.2))
        eng._fused = False
        eng.native = False
        return realistic(engine=eng)

    def realistic_python():  # the fused path in Python: the compiled plant step off
        eng = PinocchioEngine(plant, SinusoidalVelocityDisturbance(0.2))
        eng.native = False
        return realistic(engine=eng)

    def faithful(engine="pinocchio"):  # the benchmark's plant, by the robot's rules
        rig = build_rig(
            panda,
            "faithful",
            DT,
            disturbance=SinusoidalVelocityDisturbance(0.2),
            arm=plant,
            friction=SigmoidFriction.panda(),
        )
        ctrl = family("DSMC per joint + observer").make(
            panda, DT, None, latency=rig.latency, drive=rig.actuators
        )
        return simulate(
            panda,
            ctrl,
            slow_ref,  # within the Panda's speed limits: the run is not stopped by a rule
            plant=rig.plant,
            actuators=rig.actuators,
            sensors=rig.sensors,
            disturbance=rig.disturbance,
            safety=rig.safety,
            robot_gravity=rig.robot_gravity,
            faults=[LossOfEffectiveness("panda_joint2", schedule=Step(1.0), factor=0.7)],
            engine=engine,
            **common,
        )

    def ideal(engine="pinocchio"):
        return simulate(panda, dsmc(), ref, engine=engine, **common)

    def ideal_python():
        eng = PinocchioEngine(panda)
        eng.native = False
        return ideal(engine=eng)

    def mujoco():
        return simulate(panda, dsmc(), ref, engine="mujoco", **common)

    runs = {
        "realistic": realistic,
        "realistic_python": realistic_python,
        "faithful": faithful,
        "general": general,
        "ideal": ideal,
        "ideal_python": ideal_python,
    }
    return panda, plant, runs, mujoco


def _digest(res) -> str:
    h = hashlib.sha256()
    for name in ("q", "v", "q_meas", "v_meas", "tau_cmd", "tau_applied", "saturated"):
        h.update(np.ascontiguousarray(getattr(res, name)).tobytes())
    return h.hexdigest()[:16]


def bench_loops(rounds: int = 3) -> dict:
    """Per-period cost of each loop and of its raw calls, interleaved, the best of ``rounds``."""
    panda, plant, runs, mujoco = _panda_runs()
    m, d = panda.model, panda.model.createData()
    mp, dp = plant.model, plant.model.createData()
    first = {k: fn() for k, fn in runs.items()}  # warm-up, and the states of the baselines
    for k, res in first.items():  # every period is run: none stopped by a rule or diverged
        if res.t.shape[0] != STEPS + 1:
            raise RuntimeError(
                f"the {k} loop stopped after {res.t.shape[0]} of {STEPS + 1} periods"
            )
    res = first["realistic"]
    idx = np.linspace(0, STEPS, 64).astype(int)
    states = [(res.q[k], res.v[k], res.tau_applied[k]) for k in idx]
    it = iter(range(10**9))

    def tick():
        q, v, _ = states[next(it) % 64]
        pin.crba(m, d, q)
        pin.computeCoriolisMatrix(m, d, q, v)
        pin.computeGeneralizedGravity(m, d, q)
        pin.computeMinverse(m, d, q)

    def aba():
        q, v, tau = states[next(it) % 64]
        pin.aba(mp, dp, q, v, tau)

    best = {k: np.inf for k in (*runs, "tick", "aba")}
    for _ in range(rounds):
        best["tick"] = min(best["tick"], per_call_us(tick, 4000))
        best["aba"] = min(best["aba"], per_call_us(aba, 4000))
        for k, fn in runs.items():
            t0 = time.perf_counter()
            fn()
            best[k] = min(best[k], (time.perf_counter() - t0) / STEPS * 1e6)
    raw = best["tick"] + 4 * best["aba"]
    u, prev, alpha, out7 = (np.full(7, x) for x in (1.0, 0.5, 0.3, 0.0))
    out = {
        # one call of a small compiled kernel (the lag stage's) on 7 joints: numba's
        # dispatch, the floor of every kernel call in a period
        "kernel_call_us": per_call_us(lambda: lag(u, prev, alpha, out7), 20000),
        "per_step_us": best,
        "raw_pinocchio_us": raw,
        "realistic_ratio": best["realistic"] / raw,
        "faithful_ratio": best["faithful"] / raw,
        "ideal_ratio": best["ideal"] / raw,
        "general_path_ratio": best["general"] / raw,
        "realistic_python_ratio": best["realistic_python"] / raw,
        "ideal_python_ratio": best["ideal_python"] / raw,
        "compiled_step": native.STATUS,
        "fused_equals_general": _digest(first["realistic"]) == _digest(first["general"]),
        "compiled_equals_python": (
            _digest(first["realistic"]) == _digest(first["realistic_python"])
            and _digest(first["ideal"]) == _digest(first["ideal_python"])
        ),
    }
    try:
        out["mujoco"] = _bench_mujoco(panda, mujoco, rounds)
    except ImportError:  # an extra: the row is left out
        pass
    return out


def _bench_mujoco(panda, run, rounds: int) -> dict:
    import mujoco

    from ftc_pin.plant.mujoco import MujocoEngine

    res = run()
    eng = MujocoEngine(panda)
    mm, md = eng.model, eng.data
    mm.opt.timestep = DT
    ctrl = AdaptiveDSMC.for_robot(panda, DT, law="per_joint")
    idx = np.linspace(0, STEPS, 64).astype(int)
    samples = [(res.q[k], res.v[k], res.q_ref[k], res.v_ref[k], res.a_ref[k]) for k in idx]
    it = iter(range(10**9))

    def step():
        mujoco.mj_step(mm, md)

    def law():
        ctrl.compute(*samples[next(it) % 64])

    best = {"loop": np.inf, "mj_step": np.inf, "controller": np.inf}
    for _ in range(rounds):
        md.qpos[:] = res.q[STEPS // 2]
        best["mj_step"] = min(best["mj_step"], per_call_us(step, 2000))
        best["controller"] = min(best["controller"], per_call_us(law, 4000))
        t0 = time.perf_counter()
        run()
        best["loop"] = min(best["loop"], (time.perf_counter() - t0) / STEPS * 1e6)
    base = best["mj_step"] + best["controller"]
    return {"per_step_us": best, "baseline_us": base, "ratio": best["loop"] / base}


# ------------------------------------------------------------------ 2. paper, reproduce
def bench_paper_case(duration: float = 20.0) -> dict:
    dt = 1e-4
    gains = DSMCGains.two_link_tuned()
    robot = load_robot("two_link", gravity=9.8)
    ctrl = AdaptiveDSMC(robot, gains, dt)
    fault = [LossOfEffectiveness("joint2", schedule=Step(10.0), factor=0.2)]
    dist = SinusoidalVelocityDisturbance(0.2)
    kw = dict(dt=dt, disturbance=dist, progress=False)
    simulate(robot, ctrl, Sinusoid.paper(), duration=0.05, **kw)  # warm-up
    t0 = time.perf_counter()
    res = simulate(robot, ctrl, Sinusoid.paper(), duration=duration, faults=fault, **kw)
    t_ftc = time.perf_counter() - t0
    eng = PinocchioEngine(robot, dist)
    eng.native = False  # the same run with the plant step in Python
    t0 = time.perf_counter()
    res_py = simulate(
        robot, ctrl, Sinusoid.paper(), duration=duration, faults=fault, engine=eng, **kw
    )
    t_py = time.perf_counter() - t0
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
        "python_step_s": t_py,
        "python_step_ratio": t_py / t_hand,
        "compiled_equals_python": _digest(res) == _digest(res_py),
        "max_abs_q_difference_rad": float(diff.max()),
        "agree_to_1e-9_rad_until_s": float(res.t[first[0]]) if first.size else duration,
    }


def bench_reproduce() -> dict:
    """``ftc-pin reproduce`` as a user runs it: a fresh process, both gain sets, the figures."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        exe = shutil.which("ftc-pin", path=str(Path(sys.executable).parent)) or "ftc-pin"
        subprocess.run([exe, "reproduce", "--out", tmp], check=True, capture_output=True)
        return {"wall_s": time.perf_counter() - t0}


# ------------------------------------------------------------------ 4. same numbers
PLAIN = """
import sys
sys.path.insert(0, {here!r})
from run import _digest, _panda_runs
print(_digest(_panda_runs()[2]["realistic"]()))
"""


def bench_plain_python() -> dict:
    """The realistic run's bytes with numba and as plain Python (NUMBA_DISABLE_JIT=1)."""
    out = {}
    for flag in ("0", "1"):
        code = PLAIN.format(here=str(Path(__file__).parent))
        env = {**os.environ, "NUMBA_DISABLE_JIT": flag}
        t0 = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        )
        out["numba" if flag == "0" else "python"] = {
            "digest": done.stdout.strip().splitlines()[-1],
            "wall_s": time.perf_counter() - t0,
        }
    out["same"] = out["numba"]["digest"] == out["python"]["digest"]
    return out


def machine() -> dict:
    def ver(name):
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return None

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    names = ("pin", "numpy", "numba", "mujoco", "ftc_pin", "optuna", "dask")
    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
        "load_average_1min_at_start": load,
        "packages": {n: ver(n) for n in names},
        "backend": _jit.BACKEND,
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
        "OPENBLAS_L2_SIZE": os.environ.get("OPENBLAS_L2_SIZE"),
    }


def rows(r: dict) -> list[tuple[str, str, str, str, str, str]]:
    """(measure, ftc_pin, baseline, ratio, target, met) for the table."""
    lp, out = r["loops"], []
    us, raw = lp["per_step_us"], lp["raw_pinocchio_us"]
    base = f"{raw:.1f} us: tick {us['tick']:.1f} + 4 ABA x {us['aba']:.2f}"
    for key, label, target in (
        ("faithful", "robot-faithful Panda loop (the benchmark's), per period", 2.5),
        ("realistic", "realistic Panda loop (DSMC per joint + observer), per period", 2.5),
        ("ideal", "ideal Panda loop (DSMC per joint), per period", 1.5),
    ):
        if key not in us:
            continue
        ratio = us[key] / raw
        met = "yes" if ratio <= target else "no"
        out.append((label, f"{us[key]:.1f} us", base, f"{ratio:.2f}x", f"<= {target}x", met))
    for key, label in (
        ("realistic_python", "  the same realistic loop, plant step in Python"),
        ("ideal_python", "  the same ideal loop, plant step in Python"),
    ):
        if key in us:
            ratio = lp[f"{key}_ratio"]
            out.append((label, f"{us[key]:.1f} us", "", f"{ratio:.2f}x", "", ""))
    out.append(
        (
            "  the same realistic loop, engine's general path",
            f"{us['general']:.1f} us",
            "",
            f"{lp['general_path_ratio']:.2f}x",
            "",
            "",
        )
    )
    if "kernel_call_us" in lp:
        k = lp["kernel_call_us"]
        out.append(("  one call of a small compiled kernel", f"{k:.2f} us", "", "", "", ""))
    if "mujoco" in lp:
        mj = lp["mujoco"]
        b = mj["per_step_us"]
        out.append(
            (
                "ideal Panda loop on the MuJoCo engine, per period",
                f"{b['loop']:.1f} us",
                f"{mj['baseline_us']:.1f} us: mj_step {b['mj_step']:.1f} + law "
                f"{b['controller']:.1f}",
                f"{mj['ratio']:.2f}x",
                "<= 1.5x",
                "yes" if mj["ratio"] <= 1.5 else "no",
            )
        )
    p = r["paper_case"]
    out.append(
        (
            f"paper case 2, {p['duration_s']:g} s at dt = 1e-4 s",
            f"{p['ftc_pin_s']:.2f} s",
            f"{p['hand_written_s']:.2f} s hand-written",
            f"{p['ratio']:.2f}x",
            "<= 1.5x",
            "yes" if p["ratio"] <= 1.5 else "no",
        )
    )
    if "python_step_s" in p:
        out.append(
            (
                "  the same paper case, plant step in Python",
                f"{p['python_step_s']:.2f} s",
                "",
                f"{p['python_step_ratio']:.2f}x",
                "",
                "",
            )
        )
    if "reproduce" in r:
        w = r["reproduce"]["wall_s"]
        ok = "yes" if w < 20 else "no"
        out.append(("ftc-pin reproduce (8 runs, 18 figures)", f"{w:.1f} s", "", "", "< 20 s", ok))
    studies = dict(r.get("studies", {}))
    cap = studies.pop("machine_ceiling", None)
    if cap is not None:
        out.append(
            (
                "two simulation processes at once vs one alone (the machine's ceiling)",
                f"{cap['two_processes']:.2f} sim s / s",
                f"{cap['one_process']:.2f} sim s / s alone",
                f"{cap['ratio']:.2f}x",
                "",
                "",
            )
        )
    for name, s in studies.items():
        out.append(
            (
                f"{name} on 2 workers vs 1 ({s['simulated_s']:.0f} simulated s)",
                f"{s['sim_per_wall_2_workers']:.2f} sim s / s",
                f"{s['sim_per_wall_1_worker']:.2f} sim s / s on 1",
                f"{s['ratio']:.2f}x"
                + (f" ({s['of_ceiling']:.0%} of the ceiling)" if "of_ceiling" in s else ""),
                ">= 1.9x",
                "yes" if s["met"] else "no",
            )
        )
    same = [lp["fused_equals_general"], r["plain_python"]["same"]]
    same += [lp.get("compiled_equals_python", True), p.get("compiled_equals_python", True)]
    same += [s["same_numbers"] for s in studies.values()]
    label = "same numbers: compiled/Python step, fused/general, numba/Python, 1/2 workers"
    out.append((label, "", "", "", "", ""))
    out[-1] = (*out[-1][:5], "yes" if all(same) else "NO")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the studies (about 15 min)")
    ap.add_argument("--scale", type=float, default=2.0, help="the studies' work (2: ~2 min each)")
    ap.add_argument("--out", default=str(Path(__file__).with_name("results.json")))
    ap.add_argument("--markdown", help="also write the table as Markdown to this file")
    ap.add_argument("--from-json", help="print the table of an earlier run's JSON (no timing)")
    ap.add_argument(
        "--doc", help="also replace the summary and table block of this doc (docs/performance.md)"
    )
    args = ap.parse_args()
    if args.from_json:
        return report(json.loads(Path(args.from_json).read_text()), args.markdown, args.doc)
    command = "python benchmarks/run.py" + "".join(
        f" {a}" for a in sys.argv[1:] if not a.startswith("--doc") and a != args.doc
    )
    results: dict = {
        "machine": machine(),
        "command": command,
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
    }
    results["loops"] = bench_loops()
    results["paper_case"] = bench_paper_case()
    results["reproduce"] = bench_reproduce()
    results["plain_python"] = bench_plain_python()
    if not args.quick:
        results["studies"] = bench_studies(args.scale)
    results["machine"]["load_average_1min_at_end"] = os.getloadavg()[0]
    Path(args.out).write_text(json.dumps(results, indent=1, default=float) + "\n")
    report(results, args.markdown, args.doc)
    print(f"wrote {args.out}")
    return 0


BEGIN, END = "<!-- benchmarks/run.py: begin -->", "<!-- benchmarks/run.py: end -->"


def summary(results: dict) -> str:
    """The run's verdict in words, from the same rows as the table (so the two agree)."""
    targets = [r for r in rows(results) if r[4]]
    met = [r for r in targets if r[5] == "yes"]
    missed = [r for r in targets if r[5] != "yes"]

    def say(r):
        value = r[3] or r[1]
        if value.endswith(")"):  # "1.94x (97% of the ceiling)"
            return f"{r[0].strip()}: {value[:-1]}; target {r[4]})"
        return f"{r[0].strip()}: {value} (target {r[4]})"

    text = f"**{len(met)} of the {len(targets)} speed targets are met in this run.**"
    if met:
        text += " Met: " + "; ".join(say(r) for r in met) + "."
    if missed:
        text += " Not met: " + "; ".join(say(r) for r in missed) + "."
    same = rows(results)[-1]
    text += (
        " Every fast path gives the same numbers as its reference path: "
        + ("yes" if same[5] == "yes" else "**NO**")
        + f" ({same[0].removeprefix('same numbers: ')})."
    )
    m = results["machine"]
    p = m["packages"]
    text += (
        f"\n\nOne run of `{results.get('command', 'benchmarks/run.py')}`"
        f"{' on ' + results['date'] if results.get('date') else ''}: {m['cpus']} cpus, "
        f"load {m['load_average_1min_at_start']:.2f} at its start"
        + (
            f" and {m['load_average_1min_at_end']:.2f} at its end"
            if "load_average_1min_at_end" in m
            else ""
        )
        + f", Python {m['python']}, "
        f"pin {p['pin']}, numpy {p['numpy']}, numba {p['numba']}, MuJoCo {p['mujoco']}; "
        f"the compiled plant step {results['loops'].get('compiled_step', 'absent')}."
    )
    return text


def markdown_table(results: dict) -> str:
    head = ("measure", "ftc_pin", "baseline (same run)", "ratio", "target", "met")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(str(x) for x in row) + " |" for row in rows(results)]
    return "\n".join(lines)


def write_doc(results: dict, doc: str) -> None:
    """Replace the block between BEGIN and END in ``doc`` by the summary and the table."""
    path = Path(doc)
    text = path.read_text()
    if BEGIN not in text or END not in text:
        raise SystemExit(f"{doc}: no {BEGIN} ... {END} block to replace")
    a, b = text.index(BEGIN) + len(BEGIN), text.index(END)
    block = f"\n{summary(results)}\n\n{markdown_table(results)}\n"
    path.write_text(text[:a] + block + text[b:])


def report(results: dict, markdown: str | None, doc: str | None = None) -> int:
    """Print the table (and write it as Markdown, and into a doc's block)."""
    table = rows(results)
    head = ("measure", "ftc_pin", "baseline (same run)", "ratio", "target", "met")
    widths = [max(len(str(x[i])) for x in (head, *table)) for i in range(6)]
    print(" | ".join(h.ljust(w) for h, w in zip(head, widths)))
    print("-+-".join("-" * w for w in widths))
    for row in table:
        print(" | ".join(str(x).ljust(w) for x, w in zip(row, widths)))
    m = results["machine"]
    print(
        f"\npython {m['python']}, {m['cpus']} cpus, load {m['load_average_1min_at_start']}, "
        f"pin {m['packages']['pin']}, numpy {m['packages']['numpy']}, numba "
        f"{m['packages']['numba']}, mujoco {m['packages']['mujoco']}"
    )
    print("\n" + summary(results))
    if markdown:
        Path(markdown).write_text(markdown_table(results) + "\n")
    if doc:
        write_doc(results, doc)
        print(f"wrote the summary and the table into {doc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
