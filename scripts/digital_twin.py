"""The digital-twin check: one scenario through simulate() and through a simulated Franka.

    python scripts/digital_twin.py [--out out/digital_twin]      # about 2 min on 2 cores

The scenario: the simulated FR3's model (its URDF with the MJCF's rotor inertia,
``franky_sim_model()``), a minimum-jerk stroke of 0.3/0.2 rad out and back twice
(1.5 s per move), a 50 % loss of effectiveness on joint 4 from 2 s on the command
path, 6 s at 1 kHz, the safety layer recording only (every route sends the same
law's commands untouched). Routes:

1. ``simulate``, Pinocchio engine, the plant is the model (the ideal twin);
2. ``simulate``, Pinocchio engine, the plant with the MJCF's joint damping and
   friction loss as viscous and Coulomb friction (what the model does not know);
3. ``simulate``, MuJoCo engine built from the URDF (another integrator, no friction);
4. the same loop on franky-sim through pylibfranka (MuJoCo FR3 MJCF, its
   ``implicitfast`` integrator, the robot adding gravity from its URDF).

Each controller also runs on franky-sim with the safety layer acting, with the
model and with the model *without* the MJCF's rotor inertia (what a URDF alone gives).

Writes ``twin.json`` and ``twin.md`` (the table of docs/robot.md) to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from ftc_pin import (
    AdaptiveDSMC,
    ComputedTorquePD,
    FrankaRobot,
    LossOfEffectiveness,
    SafetyLimits,
    Step,
    run,
    simulate,
)
from ftc_pin.active import ObserverCompensated
from ftc_pin.backends.franky_sim import FrankySim, franky_sim_mjcf_joints, franky_sim_model
from ftc_pin.plant import PlantChange, make_plant
from ftc_pin.references import MinimumJerkPath

DT = 1e-3
DURATION = 6.0
STROKE = np.array([0.3, 0.2, -0.2, 0.3, 0.2, -0.2, 0.3])
FAULT = LossOfEffectiveness("joint4", schedule=Step(2.0), factor=0.5)


def controllers(fr3):
    """Each controller of the comparison for the model ``fr3``."""
    return {
        "CTC-PD + observer": lambda: ObserverCompensated(ComputedTorquePD.for_robot(fr3, DT), 30.0),
        "DSMC per joint + observer": lambda: ObserverCompensated(
            AdaptiveDSMC.for_robot(fr3, dt=DT, law="per_joint"), 30.0
        ),
        # the benchmark's command path: its own 800 N m/s bound, hedged at 10 rad/s
        # (``ftc_pin.studies.benchmark.families``), at the for_robot point
        "DSMC per joint + observer, bound 800 N m/s, hedged": lambda: ObserverCompensated(
            AdaptiveDSMC.for_robot(fr3, dt=DT, law="per_joint"),
            30.0,
            command_rate=800.0,
            hedge=10.0,
        ),
    }


def verdict(res) -> str:
    return res.safety.summary().replace("\n", "; ") if res.stopped else "ran to the end, no trip"


def row(res, ref_res=None) -> dict:
    out = {
        "max_error_rad": float(res.max_error().max()),
        "max_error_after_fault_rad": float(res.max_error(2.0).max()),
        "final_error_rad": float(np.abs(res.z[-1]).max()),
        "rms_error_rad": float(res.rms_error().max()),
        "rate_limited_share": float(res.safety.rate_limited.any(axis=1).mean()),
        "would_stop": res.safety.first().describe() if res.safety.trips else "",
        "chattering_Nm_per_s": float(res.chattering_index().max()),
    }
    if ref_res is not None:
        out["max_q_gap_to_robot_rad"] = float(np.abs(res.q - ref_res.q).max())
        out["max_tau_gap_to_robot_Nm"] = float(np.abs(res.tau_cmd - ref_res.tau_cmd).max())
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/digital_twin")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fr3 = franky_sim_model()
    bare = franky_sim_model(armature=False)
    mj = franky_sim_mjcf_joints()
    friction = PlantChange(
        damping={j: v["damping"] for j, v in mj.items()},
        coulomb={j: v["frictionloss"] for j, v in mj.items()},
    )
    rough = make_plant(fr3, friction)
    record = SafetyLimits.record_only()
    table: dict = {"scenario": __doc__.split("\n\n")[1].strip(), "controllers": {}}
    t0 = time.time()
    with FrankySim() as sim:
        robot = FrankaRobot(sim.address, fr3)

        def stroke():  # from where the robot is now, at rest (a stopped run leaves it moving)
            for _ in range(5000):
                if np.abs(robot.connect().read_once().dq).max() < 1e-4:
                    break
                time.sleep(0.002)
            q0 = robot.current_position()
            return MinimumJerkPath([q0, q0 + STROKE, q0, q0 + STROKE, q0], 1.5)

        for name, make in controllers(fr3).items():
            ref = stroke()
            real = run(robot, make(), ref, duration=DURATION, faults=[FAULT], safety=record)
            enforced = run(robot, make(), stroke(), duration=DURATION, faults=[FAULT])
            no_rotors = run(
                robot, controllers(bare)[name](), stroke(), duration=DURATION, faults=[FAULT]
            )
            kw = dict(duration=DURATION, dt=DT, q0=real.q[0], command_faults=[FAULT])
            routes = {
                "simulate, Pinocchio, plant = model": simulate(fr3, make(), ref, **kw),
                "simulate, Pinocchio, MJCF friction in the plant": simulate(
                    fr3, make(), ref, plant=rough, **kw
                ),
                "simulate, MuJoCo engine (URDF)": simulate(fr3, make(), ref, engine="mujoco", **kw),
            }
            rows = {k: row(v, real) for k, v in routes.items()}
            rows["franky-sim through pylibfranka"] = row(real)
            table["controllers"][name] = {
                "routes": rows,
                "on the robot, enforced": verdict(enforced),
                "on the robot, enforced, model without rotor inertia": verdict(no_rotors),
            }
            print(name, json.dumps(table["controllers"][name], indent=1), flush=True)
        robot.disconnect()
    table["wall_time_s"] = round(time.time() - t0, 1)
    (out / "twin.json").write_text(json.dumps(table, indent=1))
    lines = []
    for name, c in table["controllers"].items():
        lines += [
            f"**{name}** (on franky-sim, the safety layer acting: {c['on the robot, enforced']})",
            "",
            "| route | max error [rad] | after the fault | final | max q gap to the robot "
            "[rad] | max torque gap [N m] | rate-limited share | chattering [N m/s] |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for route, r in c["routes"].items():
            gap = r.get("max_q_gap_to_robot_rad")
            tgap = r.get("max_tau_gap_to_robot_Nm")
            lines.append(
                f"| {route} | {r['max_error_rad']:.4f} | {r['max_error_after_fault_rad']:.4f} | "
                f"{r['final_error_rad']:.5f} | {'-' if gap is None else f'{gap:.4f}'} | "
                f"{'-' if tgap is None else f'{tgap:.2f}'} | {r['rate_limited_share']:.3f} | "
                f"{r['chattering_Nm_per_s']:.3g} |"
            )
        lines += [
            "",
            "Without the rotor inertia in the model, on franky-sim with the layer acting: "
            + c["on the robot, enforced, model without rotor inertia"],
            "",
        ]
    (out / "twin.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
