"""The control tick's cost: per controller against raw Pinocchio calls, and its latency on a robot.

    python benchmarks/tick.py                 # about 3 minutes on 2 cores
    python benchmarks/tick.py --seconds 10    # a shorter latency run

1. **Tick against Pinocchio** (Panda model, no robot): the mean time of one
   ``ControlLoop.step`` (controller, observer, command-path fault injection, the
   safety layer acting, the recorder) for every controller of the benchmark,
   against one tick of raw Pinocchio calls measured in the same run (crba +
   computeCoriolisMatrix + computeGeneralizedGravity + computeMinverse).
2. **Latency on a robot**: a run of ``--seconds`` at 1 kHz against franky-sim
   (the FR3 model, through pylibfranka, lockstep): the tick's p50, p99, p99.9,
   max and the periods past the 1 ms deadline, with the garbage collector
   frozen; and the whole cycle (read to read).

Prints the tables and writes ``benchmarks/tick.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import timeit
from pathlib import Path

import numpy as np
import pinocchio as pin

from ftc_pin import (
    AdaptiveDSMC,
    ComputedTorquePD,
    ComputedTorquePID,
    FrankaRobot,
    LossOfEffectiveness,
    Measurement,
    SafetyLimits,
    SlidingModeControl,
    Step,
    SuperTwistingSMC,
    load_robot,
    run,
)
from ftc_pin.active import ObserverCompensated
from ftc_pin.references import MinimumJerkPath
from ftc_pin.runtime import ControlLoop
from ftc_pin.studies.panda import PANDA_WAYPOINTS

DT = 1e-3


def per_call_us(fn, number: int, repeat: int = 7) -> float:
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def controllers(robot):
    def obs(c):
        return ObserverCompensated(c, 30.0)

    return {
        "CTC-PD": lambda: ComputedTorquePD.for_robot(robot, DT),
        "CTC-PID": lambda: ComputedTorquePID.for_robot(robot, DT),
        "SMC": lambda: SlidingModeControl.for_robot(robot, DT),
        "super-twisting": lambda: SuperTwistingSMC.for_robot(robot, DT),
        "DSMC paper law": lambda: AdaptiveDSMC.for_robot(robot, DT, law="paper"),
        "DSMC per joint": lambda: AdaptiveDSMC.for_robot(robot, DT, law="per_joint"),
        "CTC-PD + observer": lambda: obs(ComputedTorquePD.for_robot(robot, DT)),
        "CTC-PID + observer": lambda: obs(ComputedTorquePID.for_robot(robot, DT)),
        "DSMC per joint + observer": lambda: obs(
            AdaptiveDSMC.for_robot(robot, DT, law="per_joint")
        ),
    }


def bench_ticks() -> dict:
    robot = load_robot("panda")
    ref = MinimumJerkPath(PANDA_WAYPOINTS, 1.5)
    steps = 4000
    q_ref, v_ref, _ = ref.sample(np.arange(steps + 1) * DT)
    rng = np.random.default_rng(0)
    qs = q_ref + rng.normal(0, 0.01, q_ref.shape)
    vs = v_ref + rng.normal(0, 0.05, v_ref.shape)
    m, d = robot.model, robot.model.createData()
    it = iter(range(10**9))

    def raw():
        k = next(it) % steps
        q, v = qs[k], vs[k]
        pin.crba(m, d, q)
        pin.computeCoriolisMatrix(m, d, q, v)
        pin.computeGeneralizedGravity(m, d, q)
        pin.computeMinverse(m, d, q)

    raws = [per_call_us(raw, 4000)]
    out: dict = {}
    faults = [LossOfEffectiveness("panda_joint4", schedule=Step(1.0), factor=0.5)]
    loose = SafetyLimits(
        chatter_periods=10**4, chatter_fraction=1.0, position_margin=None, velocity_fraction=None
    )
    for name, make in controllers(robot).items():
        loop = ControlLoop(make(), ref, steps, faults=faults, safety=loose)
        meas = [Measurement(k, k * DT, qs[k], vs[k]) for k in range(steps + 1)]
        loop.reset()
        for k in range(50):  # warm up (numba's first call)
            loop.step(meas[k])
        best = float("inf")
        for _ in range(5):
            loop.reset()
            t0 = timeit.default_timer()
            for mm in meas[:steps]:
                loop.step(mm)
            best = min(best, (timeit.default_timer() - t0) / steps * 1e6)
        out[name] = {"tick_us": best}
        raws.append(per_call_us(raw, 4000))  # between every two controllers: noise hits both
    out["raw_pinocchio_us"] = min(raws)
    for name in controllers(robot):
        out[name]["ratio"] = out[name]["tick_us"] / out["raw_pinocchio_us"]
    return out


def bench_parts() -> dict:
    """Where a tick goes: the DSMC's compute alone, and CTC-PD's tick with the layer off or on."""
    robot = load_robot("panda")
    ref = MinimumJerkPath(PANDA_WAYPOINTS, 1.5)
    steps = 4000
    q_ref, v_ref, a_ref = ref.sample(np.arange(steps + 1) * DT)
    qs = q_ref + 0.01
    meas = [Measurement(k, k * DT, qs[k], v_ref[k]) for k in range(steps + 1)]
    dsmc = AdaptiveDSMC.for_robot(robot, DT, law="per_joint")
    it = iter(range(10**9))

    def compute():
        k = next(it) % steps
        dsmc.compute(qs[k], v_ref[k], q_ref[k], v_ref[k], a_ref[k])

    out = {"dsmc_per_joint_compute_us": per_call_us(compute, 4000)}
    acting = SafetyLimits(
        chatter_periods=10**4, chatter_fraction=1.0, position_margin=None, velocity_fraction=None
    )
    for label, limits in (("recording", SafetyLimits.record_only()), ("acting", acting)):
        loop = ControlLoop(ComputedTorquePD.for_robot(robot, DT), ref, steps, safety=limits)
        best = float("inf")
        for _ in range(5):
            loop.reset()
            t0 = timeit.default_timer()
            for m in meas[:steps]:
                loop.step(m)
            best = min(best, (timeit.default_timer() - t0) / steps * 1e6)
        out[f"ctc_pd_tick_safety_{label}_us"] = best
    return out


def bench_pause() -> dict:
    """The same tick back to back and with a 0.7 ms sleep between ticks (as on a robot)."""
    import time

    robot = load_robot("panda")
    ref = MinimumJerkPath(PANDA_WAYPOINTS, 1.5)
    steps = 2000
    q_ref, v_ref, _ = ref.sample(np.arange(steps + 1) * DT)
    meas = [Measurement(k, k * DT, q_ref[k] + 0.01, v_ref[k]) for k in range(steps + 1)]
    out = {}
    for pause in (0.0, 0.0007):
        ctrl = ObserverCompensated(ComputedTorquePD.for_robot(robot, DT), 30.0)
        loop = ControlLoop(ctrl, ref, steps)
        loop.reset()
        for m in meas[:50]:
            loop.step(m)
        loop.reset()
        for m in meas[:steps]:
            loop.step(m)
            if pause:
                time.sleep(pause)
        out[f"pause_{pause * 1e3:g}ms_p50_us"] = float(np.median(loop._TICK[:steps]) * 1e6)
    return out


def bench_latency(seconds: float) -> dict:
    from ftc_pin.backends.franky_sim import FrankySim, franky_sim_model

    fr3 = franky_sim_model()
    stroke = np.array([0.2, 0.15, -0.15, 0.2, 0.15, -0.15, 0.2])
    out = {}
    with FrankySim() as sim:
        robot = FrankaRobot(sim.address, fr3)
        q0 = robot.current_position()
        moves = int(np.ceil(seconds / 1.5)) + 1
        ref = MinimumJerkPath([q0 + (i % 2) * stroke for i in range(moves + 1)], 1.5)
        for name, make in {
            "CTC-PD + observer": lambda: ObserverCompensated(
                ComputedTorquePD.for_robot(fr3, DT), 30.0
            ),
            "DSMC per joint + observer": lambda: ObserverCompensated(
                AdaptiveDSMC.for_robot(fr3, DT, law="per_joint"), 30.0
            ),
        }.items():
            # the chattering stop off, so that the run lasts: the tick is what is timed
            limits = SafetyLimits(chatter_periods=10**4, chatter_fraction=1.0)
            res = run(robot, make(), ref, duration=seconds, safety=limits)
            tm = res.timing
            out[name] = {
                "periods": int(tm.tick.size),
                "tick_us": {k: v * 1e6 for k, v in tm.percentiles("tick").items()},
                "cycle_us": {k: v * 1e6 for k, v in tm.percentiles("cycle").items()},
                "misses": tm.misses(),
                "gc": tm.gc,
                "stopped": res.safety.summary() if res.stopped else "",
            }
        robot.disconnect()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="latency run [s] (default: 60)")
    ap.add_argument("--no-robot", action="store_true", help="skip the latency run")
    args = ap.parse_args()
    res = {"machine": platform.platform(), "python": platform.python_version()}
    res["ticks"] = bench_ticks()
    raw = res["ticks"]["raw_pinocchio_us"]
    print(f"raw Pinocchio tick (crba + Coriolis + gravity + Minverse, Panda): {raw:.2f} us")
    print("| controller | tick [us] | tick / raw Pinocchio |")
    print("|---|---|---|")
    for name, r in res["ticks"].items():
        if isinstance(r, dict):
            print(f"| {name} | {r['tick_us']:.1f} | {r['ratio']:.2f} |")
    res["parts"] = parts = bench_parts()
    print(
        f"DSMC per joint compute alone {parts['dsmc_per_joint_compute_us']:.1f} us; CTC-PD tick "
        f"with the safety layer recording {parts['ctc_pd_tick_safety_recording_us']:.1f} us, "
        f"acting {parts['ctc_pd_tick_safety_acting_us']:.1f} us"
    )
    res["pause"] = bench_pause()
    print(
        "CTC-PD + observer tick, median: back to back "
        f"{res['pause']['pause_0ms_p50_us']:.0f} us, with a 0.7 ms sleep between ticks "
        f"{res['pause']['pause_0.7ms_p50_us']:.0f} us"
    )
    if not args.no_robot:
        res["latency"] = bench_latency(args.seconds)
        print(f"\nlatency over {args.seconds:g} s at 1 kHz against franky-sim (FR3 model):")
        print(
            "| controller | periods | tick p50 / p99 / p99.9 / max [us] | misses of 1 ms | "
            "cycle p50 / p99 / p99.9 / max [us] |"
        )
        print("|---|---|---|---|---|")
        for name, r in res["latency"].items():
            t, c = r["tick_us"], r["cycle_us"]
            print(
                f"| {name} | {r['periods']} | {t['p50']:.0f} / {t['p99']:.0f} / {t['p99.9']:.0f} / "
                f"{t['max']:.0f} | {r['misses']} | {c['p50']:.0f} / {c['p99']:.0f} / "
                f"{c['p99.9']:.0f} / {c['max']:.0f} |"
            )
    Path(__file__).with_name("tick.json").write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
