"""The ``ftc-pin`` command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .exceptions import FtcPinError
from .robot import BUNDLED_ROBOTS, load_robot


def _info(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot, gravity=args.gravity)
    print(robot.summary())
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ftc-pin", description="Fault-tolerant control of robot manipulators on Pinocchio."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="print a robot's joints, limits and friction")
    p.add_argument(
        "robot",
        nargs="?",
        default="two_link",
        help=f"a .urdf path or one of: {', '.join(BUNDLED_ROBOTS)} (default: two_link)",
    )
    p.add_argument("--gravity", type=float, default=None, help="gravity along -z [m/s^2]")
    p.set_defaults(func=_info)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except FtcPinError as exc:
        print(f"ftc-pin: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
