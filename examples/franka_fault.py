"""A 50 % loss on joint 4 at 2 s, injected on the command path of a Franka, real or simulated.

    python examples/franka_fault.py                          # a simulated Franka on loopback
    python examples/franka_fault.py --controller pd          # CTC-PD with the observer instead
    python examples/franka_fault.py --address 172.16.0.2 --model panda --i-mean-it

By default the per-joint DSMC with the momentum observer fed forward runs
against franky-sim (started here, stopped at the end). The safety layer acts:
on this law it stops the run when the command chatters (docs/robot.md). The run
is saved to ``--log`` and loaded back.
"""

from __future__ import annotations

import argparse
from contextlib import ExitStack

import numpy as np

from ftc_pin import (
    AdaptiveDSMC,
    ComputedTorquePD,
    FrankaRobot,
    LossOfEffectiveness,
    Step,
    load_result,
    load_robot,
    run,
)
from ftc_pin.active import ObserverCompensated
from ftc_pin.backends.franka import is_loopback
from ftc_pin.references import MinimumJerkPath


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--address", default=None, help="a robot's address (default: franky-sim)")
    ap.add_argument("--model", default=None, help="the model (default: the simulated FR3's)")
    ap.add_argument("--controller", choices=("dsmc", "pd"), default="dsmc")
    ap.add_argument("--duration", type=float, default=4.0)
    ap.add_argument("--log", default="franka_fault.parquet")
    ap.add_argument("--i-mean-it", action="store_true", help="the address is a robot that may move")
    args = ap.parse_args()
    if args.address and not is_loopback(args.address) and not args.i_mean_it:
        raise SystemExit(f"{args.address} is a real robot: add --i-mean-it to move it")
    with ExitStack() as stack:
        if args.address is None:
            from ftc_pin.backends.franky_sim import FrankySim, franky_sim_model

            sim = stack.enter_context(FrankySim())
            address, model = sim.address, franky_sim_model()
        else:
            address, model = args.address, load_robot(args.model or "panda")
        robot = FrankaRobot(address, model)
        stack.callback(robot.disconnect)
        joint4 = model.joint_names[3]
        if args.controller == "dsmc":
            law = AdaptiveDSMC.for_robot(model, 1e-3, law="per_joint")
        else:
            law = ComputedTorquePD.for_robot(model, 1e-3)
        ctrl = ObserverCompensated(law, 30.0)
        q0 = robot.current_position()
        ref = MinimumJerkPath([q0, q0 + 0.2, q0], 1.5)
        res = run(
            robot,
            ctrl,
            ref,
            duration=args.duration,
            faults=[LossOfEffectiveness(joint4, schedule=Step(2.0), factor=0.5)],
            log=args.log,
        )
    print(f"{type(law).__name__} + observer on {robot.name}: {len(res.t)} periods")
    print(f"max |q - q_ref| [rad]: {np.array2string(res.max_error(), precision=4)}")
    print(res.safety.summary())
    print(res.timing.summary())
    back = load_result(args.log, robot=model)
    assert np.array_equal(back.max_error(), res.max_error())
    print(f"log: {args.log} (loaded back, same metrics)")


if __name__ == "__main__":
    main()
