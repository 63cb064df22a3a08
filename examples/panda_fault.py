"""The 7-DOF Panda at 1 kHz through a loss of effectiveness, with the per-joint law.

    python examples/panda_fault.py                                # joint 2 at 50 % from 3 s
    python examples/panda_fault.py --joints panda_joint2 panda_joint4 --factor 0.4
    python examples/panda_fault.py --law paper                    # the paper's law (diverges)
    python examples/panda_fault.py --html panda.html              # a replay to share

Dependencies: ftc_pin (pip install -e .), which brings example-robot-data's Panda.
Runs in a few seconds.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ftc_pin import DivergenceError, DSMCGains
from ftc_pin.plots import plot_errors, plot_torques, plot_tracking, pyplot
from ftc_pin.studies.panda import panda_fault_scenario


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--law", choices=("per_joint", "paper"), default="per_joint")
    ap.add_argument("--dt", type=float, default=1e-3, help="control period [s] (1 kHz)")
    ap.add_argument("--joints", nargs="+", default=["panda_joint2"], help="faulted joints")
    ap.add_argument("--factor", type=float, default=0.5, help="remaining effectiveness e")
    ap.add_argument("--fault-time", type=float, default=3.0, help="fault onset [s]")
    ap.add_argument("--out", default="out/panda_fault", help="folder for the figures")
    ap.add_argument("--view", action="store_true", help="play the run in a live MeshCat view")
    ap.add_argument("--html", default=None, help="write the replay as a self-contained HTML file")
    args = ap.parse_args(argv)

    gains = DSMCGains.panda_1khz() if args.law == "per_joint" else DSMCGains.two_link_tuned()
    scenario = panda_fault_scenario(
        dt=args.dt,
        law=args.law,
        gains=gains,
        fault_joints=args.joints,
        factor=args.factor,
        fault_time=args.fault_time,
    )
    print(
        f"{scenario.name}: e = {args.factor:g} on {', '.join(args.joints)} "
        f"from {args.fault_time:g} s, {scenario.duration:g} s"
    )
    try:
        res = scenario.run(progress=None)
    except DivergenceError as exc:
        print(f"  {exc}")
        return 1
    robot = res.robot
    end = res.t[-1]
    print(
        f"  {'joint':<14}{'max|z| pre':>12}{'max|z| post':>13}{'recovery':>10}"
        f"{'peak|tau|':>11}{'limit':>8}"
    )
    for j, name in enumerate(robot.joint_names):
        ft = res.fault_tolerance_time(j, position_band=0.01, speed_band=np.inf)
        print(
            f"  {name:<14}{res.max_error(0, args.fault_time)[j]:>12.4f}"
            f"{res.max_error(end - 2, end)[j]:>13.4f}{ft:>9.2f}s"
            f"{np.abs(res.tau_cmd[:, j]).max():>11.1f}{robot.effort_limit[j]:>8.0f}"
        )
    if args.law == "per_joint":
        print("  xi_hat(end) =", np.array2string(res.controller_states["xi_hat"][-1], precision=3))

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plt = pyplot()
    for fig, name in (
        (plot_tracking(res, joints=[1, 3, 5]), "tracking"),
        (plot_errors([res], labels=[args.law], position_band=0.01), "errors"),
        (plot_torques(res, smoothing=0.02), "torque"),
    ):
        path = out / f"panda_{name}.png"
        fig.savefig(path)
        plt.close(fig)
        print(f"  wrote {path}")
    if args.view or args.html:
        from ftc_pin.viewer import FaultViewer

        with FaultViewer(robot, live=args.view) as viewer:  # a server only for --view
            if args.html:
                print(f"  wrote {viewer.save_html(res, args.html)}")
            if args.view:  # pragma: no cover - interactive
                print(f"  open {viewer.url}")
                viewer.play(res)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
