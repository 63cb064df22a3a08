"""Your own arm: load a URDF from a path, track a sinusoid, lose effectiveness on a joint.

    python examples/own_urdf.py path/to/arm.urdf
    python examples/own_urdf.py path/to/arm.urdf --fault-joint elbow --factor 0.3 --lock gripper
    python examples/own_urdf.py                       # the bundled two-link arm

Uses the per-joint law at 1 kHz with the Panda preset, a 0.1 rad, 0.25 Hz sinusoid
about the middle of each joint's range, and a fault at 2 s. Dependencies: ftc_pin.
"""

from __future__ import annotations

import argparse
from importlib import resources

import numpy as np

from ftc_pin import (
    AdaptiveDSMC,
    DivergenceError,
    DSMCGains,
    FtcPinError,
    LossOfEffectiveness,
    Sinusoid,
    SinusoidalVelocityDisturbance,
    Step,
    load_robot,
    simulate,
)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "urdf", nargs="?", default=str(resources.files("ftc_pin") / "urdf" / "two_link.urdf")
    )
    ap.add_argument("--lock", nargs="*", default=[], help="joints to lock at 0")
    ap.add_argument("--fault-joint", default=None, help="faulted joint (default: the first)")
    ap.add_argument("--factor", type=float, default=0.5)
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--duration", type=float, default=5.0)
    args = ap.parse_args(argv)
    try:
        robot = load_robot(args.urdf, locked_joints=args.lock)
        print(robot.summary())
        lo = np.where(np.isfinite(robot.lower_position_limit), robot.lower_position_limit, -1.0)
        hi = np.where(np.isfinite(robot.upper_position_limit), robot.upper_position_limit, 1.0)
        ref = Sinusoid(amplitude=0.1, frequency=0.25, offset=(lo + hi) / 2, n=robot.nv)
        joint = args.fault_joint or robot.joint_names[0]
        ctrl = AdaptiveDSMC(
            robot,
            DSMCGains.panda_1khz(),
            args.dt,
            law="per_joint",
            boundary_layer="auto",
            clip_to_effort=bool(np.all(np.isfinite(robot.effort_limit))),
        )
        q0, v0, _ = ref.evaluate(0.0)
        res = simulate(
            robot,
            ctrl,
            ref,
            duration=args.duration,
            dt=args.dt,
            q0=q0,
            v0=v0,
            faults=[LossOfEffectiveness(joint, schedule=Step(2.0), factor=args.factor)],
            disturbance=SinusoidalVelocityDisturbance(0.2),
        )
    except DivergenceError as exc:
        print(f"diverged: {exc}")
        return 1
    except FtcPinError as exc:
        print(f"error: {exc}")
        return 2
    end = res.t[-1]
    print(f"e = {args.factor:g} on {joint!r} from 2 s, per-joint law at {1 / args.dt:g} Hz:")
    for j, name in enumerate(robot.joint_names):
        print(
            f"  {name:<24} max |z| before {res.max_error(0, 2)[j]:.4f} rad, "
            f"last second {res.max_error(end - 1, end)[j]:.4f} rad, "
            f"peak |tau| {np.abs(res.tau_cmd[:, j]).max():.1f} N m"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
