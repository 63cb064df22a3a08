"""The paper's two-link arm, one of its four cases, with plots and (on request) MeshCat.

    python examples/paper_two_link.py --case 2                  # headless: metrics + PNGs
    python examples/paper_two_link.py --case 4 --html case4.html  # + a replay to share
    python examples/paper_two_link.py --case 2 --view             # + a live MeshCat view

Dependencies: ftc_pin (pip install -e .). Runs in about 15 s (20 s simulated at 10 kHz).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ftc_pin import DSMCGains
from ftc_pin.plots import plot_torques, plot_tracking, pyplot
from ftc_pin.studies.paper.cases import PAPER_CASES, PAPER_FAULT_TIME, paper_scenario


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", type=int, default=2, choices=sorted(PAPER_CASES))
    ap.add_argument("--gains", choices=("two_link_tuned", "paper"), default="two_link_tuned")
    ap.add_argument("--dt", type=float, default=1e-4, help="control period [s]")
    ap.add_argument("--out", default="out/paper_two_link", help="folder for the figures")
    ap.add_argument("--view", action="store_true", help="play the run in a live MeshCat view")
    ap.add_argument("--html", default=None, help="write the replay as a self-contained HTML file")
    args = ap.parse_args(argv)

    gains = getattr(DSMCGains, args.gains)()
    scenario = paper_scenario(args.case, gains, args.dt)
    res = scenario.run(progress=None)
    print(
        f"{scenario.name}: {PAPER_CASES[args.case].description}, {args.gains} gains, "
        f"dt = {args.dt:g} s"
    )
    end = res.t[-1]
    for j, name in enumerate(res.robot.joint_names):
        line = (
            f"  {name}: RMS |z| 5-10 s {res.rms_error(5.0, 10.0)[j]:.4f} rad, "
            f"last 5 s {res.rms_error(end - 5.0, end)[j]:.4f} rad"
        )
        if res.fault_onset is not None:
            line += f", fault-tolerance time {res.fault_tolerance_time(j):.2f} s"
        print(line)
    st = res.controller_states
    print(f"  K_hat(end) = {st['K_hat'][-1]:.3f} N m, xi_hat(end) = {st['xi_hat'][-1]:.3f}")

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plt = pyplot()
    for fig, name in (
        (plot_tracking(res, labels=[args.gains]), "tracking"),
        (plot_torques(res, labels=[args.gains]), "torque"),
    ):
        path = out / f"case{args.case}_{name}.png"
        fig.savefig(path)
        plt.close(fig)
        print(f"  wrote {path}")

    if args.view or args.html:
        from ftc_pin.viewer import FaultViewer

        with FaultViewer(res.robot, live=args.view) as viewer:  # a server only for --view
            if args.html:
                print(f"  wrote {viewer.save_html(res, args.html)}")
            if args.view:  # pragma: no cover - interactive
                print(f"  open {viewer.url} (fault at {PAPER_FAULT_TIME:g} s)")
                viewer.play(res)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
