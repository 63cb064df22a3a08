"""``ftc-pin run``: a controller, a reference and a fault on a robot at an address, and its log.

::

    ftc-pin run franky-sim --controller adaptive_dsmc --observer 30 \\
        --fault loss_of_effectiveness:joint4:0.5@2 --out run.parquet
    ftc-pin run 172.16.0.2 --model panda --controller computed_torque --observer 30 \\
        --fault loss_of_effectiveness:panda_joint4:0.5@2 --out run.parquet --i-mean-it

``franky-sim`` and ``franka-sim`` start a simulated Franka on a loopback address
for the run (franka-sim enforces the robot's reflexes). An address that is not
loopback is a real robot: the command prints the limits in force and refuses
to move it without ``--i-mean-it``.
"""

from __future__ import annotations

import argparse
import re
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from .argtypes import check_out_file, positive_float
from .exceptions import FtcPinError

__all__ = ["add_parser"]

SIMULATORS = ("franky-sim", "franka-sim")


def _fault(text: str):
    """``KIND:JOINT:VALUE@ONSET`` (``locked`` takes no value: ``locked:JOINT@ONSET``)."""
    from .faults.spec import FAULT_KINDS, make_fault

    m = re.fullmatch(r"([a-z_]+):([^:@]+)(?::([^@]+))?@([^@]+)", text.strip())
    if m is None:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected KIND:JOINT:VALUE@ONSET, e.g. loss_of_effectiveness:joint4:0.5@2"
        )
    kind, joint, value, onset = m.groups()
    if kind not in FAULT_KINDS:
        raise argparse.ArgumentTypeError(f"{kind!r}: expected one of {', '.join(FAULT_KINDS)}")
    try:
        v = None if value is None else float(value)
        return make_fault(kind, joint, v, float(onset))
    except (ValueError, FtcPinError) as exc:
        raise argparse.ArgumentTypeError(f"{text!r}: {exc}") from None


def add_parser(sub) -> None:
    from .control.registry import CONTROLLER_KINDS

    p = sub.add_parser(
        "run",
        help="run a controller with a fault on a Franka (or a simulated one) and write the log",
    )
    p.add_argument(
        "address",
        help=f"the robot's address, or {' / '.join(SIMULATORS)} for a simulated Franka on loopback",
    )
    p.add_argument(
        "--model",
        default=None,
        help="the controller's model: a .urdf path or a robot name (default: the simulated "
        "FR3's model for a simulator, panda for a robot)",
    )
    p.add_argument(
        "--controller",
        choices=tuple(CONTROLLER_KINDS),
        default="computed_torque",
        help="the law, in its for_robot design (default: computed_torque)",
    )
    p.add_argument("--law", choices=("paper", "per_joint"), default=None, help="DSMC law")
    p.add_argument(
        "--observer",
        type=positive_float,
        default=None,
        metavar="K_O",
        help="feed the momentum observer's residual forward, with this bandwidth [1/s]",
    )
    p.add_argument(
        "--fault",
        type=_fault,
        action="append",
        default=[],
        metavar="KIND:JOINT:VALUE@ONSET",
        help="a fault on the command path, e.g. loss_of_effectiveness:joint4:0.5@2 (repeatable)",
    )
    p.add_argument(
        "--stroke",
        type=positive_float,
        default=0.2,
        metavar="RAD",
        help="the reference: minimum-jerk moves of this size on every joint (towards its "
        "farther limit, at most half the room to it), out and back twice, from where the "
        "robot is (default: 0.2)",
    )
    p.add_argument(
        "--segment", type=positive_float, default=1.5, help="seconds per move (default: 1.5)"
    )
    p.add_argument("--duration", type=positive_float, default=6.0, help="seconds (default: 6)")
    p.add_argument(
        "--safety",
        choices=("enforce", "record"),
        default="enforce",
        help="the safety layer acts (default) or only records what it would do",
    )
    p.add_argument(
        "--out", default="run.parquet", help="the log to write (Parquet; default run.parquet)"
    )
    p.add_argument(
        "--i-mean-it",
        action="store_true",
        help="confirm that the address is a real robot that may move",
    )
    p.set_defaults(func=_run, run_parser=p)


def _stroke_reference(q0: np.ndarray, robot, stroke: float, segment: float):
    from .references import MinimumJerkPath

    lo, hi = robot.lower_position_limit, robot.upper_position_limit
    room_up, room_down = hi - q0, q0 - lo
    sign = np.where(room_up >= room_down, 1.0, -1.0)  # towards the farther limit
    target = q0 + sign * np.minimum(stroke, 0.5 * np.maximum(room_up, room_down))
    return MinimumJerkPath([q0, target, q0, target, q0], segment)


def _run(args: argparse.Namespace) -> int:
    from . import run
    from .active import ObserverCompensated
    from .backends.franka import FrankaRobot, is_loopback
    from .control.registry import build_controller
    from .robot.loading import load_robot
    from .runtime.injection import CommandFaults
    from .runtime.safety import SafetyLimits

    for fault in args.fault:  # a fault after the end would never act: the run would be healthy
        if fault.onset >= args.duration:
            args.run_parser.error(
                f"argument --fault: {fault!r} starts at {fault.onset:g} s, at or after the end "
                f"of the run (--duration {args.duration:g} s); give an onset before it"
            )
    check_out_file(args.out, "--out", "run.parquet")
    simulated = args.address in SIMULATORS
    if not simulated and not is_loopback(args.address) and not args.i_mean_it:
        limits = SafetyLimits()
        raise FtcPinError(
            f"{args.address} is not a loopback address: a real robot will move. The safety "
            f"layer enforces: torque rate {limits.max_torque_rate:g} N m/s per joint "
            f"(libfranka's limitRate), a stop after {limits.chatter_fraction:.0%} of "
            f"{limits.chatter_periods} periods rate-limited, the URDF's effort limits, "
            f"a stop {limits.position_margin} rad inside its position limits and above "
            f"{limits.velocity_fraction:.0%} of its velocity limits, and a watchdog of "
            f"{limits.watchdog_periods} periods. Run again with --i-mean-it to go ahead"
        )
    # everything that can be wrong is checked before a server starts or a robot is reached
    if args.model is None:
        if simulated:
            from .backends.franky_sim import franky_sim_model

            model = franky_sim_model()
        else:
            model = load_robot("panda")
    else:
        model = load_robot(args.model)
    if args.law and args.controller not in ("adaptive_dsmc", "fixed_dsmc"):
        raise FtcPinError(f"--law is an option of the DSMC, not of {args.controller}")
    CommandFaults(model, args.fault, "a robot")  # joint names, and no lock
    dt = FrankaRobot.dt
    options = {"law": args.law} if args.law else {}
    ctrl = build_controller(args.controller, model, dt, "for_robot", options)
    if args.observer is not None:
        ctrl = ObserverCompensated(ctrl, args.observer)
    with ExitStack() as stack:
        if simulated:
            if args.address == "franky-sim":
                from .backends.franky_sim import FrankySim as Server
            else:
                from .backends.franka_sim import FrankaSim as Server
            server = stack.enter_context(Server())
            address = server.address
            print(f"started {args.address} on {address}", flush=True)
        else:
            address = args.address
        backend = FrankaRobot(address, model)
        stack.callback(backend.disconnect)
        q0 = backend.current_position()
        ref = _stroke_reference(q0, model, args.stroke, args.segment)
        safety = SafetyLimits(mode=args.safety)
        print(f"running {ctrl!r} on {backend.name} for {args.duration} s", flush=True)
        result = run(
            backend,
            ctrl,
            ref,
            duration=args.duration,
            faults=args.fault,
            safety=safety,
            log=Path(args.out),
        )
    print(f"max |q - q_ref| per joint [rad]: {np.array2string(result.max_error(), precision=4)}")
    print(result.safety.summary())
    print(result.timing.summary())
    print(f"wrote {args.out} ({len(result.t)} periods); load it with ftc_pin.load_result")
    return 1 if result.stopped else 0
