"""The Panda on a realistic plant: an unmodelled payload, noise, delay, rate limit, and a fault.

    python examples/realistic_panda.py                  # headless: prints the metrics
    python examples/realistic_panda.py --engine mujoco  # the same run with MuJoCo as the plant
    python examples/realistic_panda.py --plot out.png   # and a figure

Dependencies: ftc_pin (and mujoco for --engine mujoco: pip install -e ".[mujoco]").
"""

from __future__ import annotations

import argparse

import numpy as np

from ftc_pin import ComputedTorquePD, LossOfEffectiveness, Step, load_robot, simulate
from ftc_pin.active import ObserverCompensated
from ftc_pin.plant import franka_like, payload_at
from ftc_pin.references import MinimumJerkPath
from ftc_pin.studies.panda import PANDA_WAYPOINTS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engine", choices=("pinocchio", "mujoco"), default="pinocchio")
    ap.add_argument("--factor", type=float, default=0.7, help="remaining effectiveness e")
    ap.add_argument("--joint", default="panda_joint2", help="the faulted joint")
    ap.add_argument("--plot", default=None, help="write a figure to this PNG")
    args = ap.parse_args()

    panda = load_robot("panda")  # the controller's model
    plant = payload_at(panda, "panda_link7", 1.5, com=(0.0, 0.0, 0.05))  # the true arm
    preset = franka_like(seed=0)  # 1 kHz, 1000 N m/s, 1 ms delay, lag, encoder noise
    ref = MinimumJerkPath(PANDA_WAYPOINTS, 1.5)
    q0, v0, _ = ref.evaluate(0.0)
    fault = LossOfEffectiveness(args.joint, schedule=Step(2.0), factor=args.factor)

    pd = ComputedTorquePD.for_robot(panda, preset.dt, latency=preset.latency)
    for name, ctrl in (
        ("computed-torque PD (for_robot)", pd),
        ("same + momentum observer", ObserverCompensated(pd, 30.0, drive=preset.actuators)),
    ):
        res = simulate(
            panda,
            ctrl,
            ref,
            duration=6.0,
            dt=preset.dt,
            q0=q0,
            v0=v0,
            faults=[fault],
            plant=plant,
            actuators=preset.actuators,
            sensors=preset.sensors,
            engine=args.engine,
        )
        print(
            f"{name}: max |z| before the fault {res.max_error(0.5, 2.0).max():.4f} rad, "
            f"after {res.max_error(2.0).max():.4f} rad, last second "
            f"{res.max_error(5.0).max():.4f} rad; rate-limited "
            f"{100 * res.rate_limited.mean():.1f} % of samples; engine {res.backend['engine']}"
        )
    if args.plot:
        from ftc_pin.plots import plot_errors, pyplot

        fig = plot_errors([res], labels=["PD + observer"], title="Panda, realistic plant")
        fig.savefig(args.plot)
        pyplot().close(fig)
        print(f"wrote {args.plot}")
    np.testing.assert_array_equal(res.z, res.q - res.q_ref)  # metrics use the true state


if __name__ == "__main__":
    main()
