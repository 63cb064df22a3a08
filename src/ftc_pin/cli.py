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


def _reproduce(args: argparse.Namespace) -> int:
    from .reproduce import ReproductionSettings, reproduce, summary_text

    settings = ReproductionSettings(dt=args.dt, substeps=args.substeps)
    rep = reproduce(
        args.out,
        settings,
        workers=args.workers,
        check_dt=args.check_dt,
        figures=not args.no_figures,
        doc=args.doc,
        progress=None,
    )
    print(summary_text(rep))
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

    p = sub.add_parser(
        "reproduce",
        help="run the paper's four cases (printed and documented gains), write Table 1 and figures",
    )
    p.add_argument("--out", default="reproduction", help="output folder (default: reproduction)")
    p.add_argument("--dt", type=float, default=1e-4, help="control period [s] (default: 1e-4)")
    p.add_argument("--substeps", type=int, default=1, help="plant steps per control period")
    p.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    p.add_argument("--check-dt", action="store_true", help="also run the documented gains at dt/2")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--doc", default=None, help="also write the Markdown page to this path")
    p.set_defaults(func=_reproduce)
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
