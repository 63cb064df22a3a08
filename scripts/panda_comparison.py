"""The paper's law and the per-joint generalisation on the 7-DOF Panda, side by side.

Scenario: ftc_pin.studies.panda.panda_fault_scenario (minimum-jerk path through
four waypoints, 50 % loss of effectiveness on panda_joint2 at 3 s, disturbance
0.2 sin(q')), at several control rates. Writes the table into docs/panda.md
between the markers and the figures into docs/panda/.

    python scripts/panda_comparison.py          # about 2 minutes on 2 cores
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

import numpy as np

from ftc_pin import DSMCGains
from ftc_pin.exceptions import DivergenceError
from ftc_pin.plant import franka_like, payload_at
from ftc_pin.studies.panda import panda_fault_scenario
from ftc_pin.studies.runner import run_all

BEGIN, END = "<!-- panda:begin -->", "<!-- panda:end -->"
FAULT_TIME = 3.0

IDEAL, REAL = "ideal", "franka-like + 1.5 kg payload"
RUNS = [
    # label, law, gains preset, dt, plant
    ("paper law, two_link_tuned gains", "paper", "two_link_tuned", 1e-3, IDEAL),
    ("paper law, two_link_tuned gains", "paper", "two_link_tuned", 5e-4, IDEAL),
    ("paper law, two_link_tuned gains", "paper", "two_link_tuned", 1e-4, IDEAL),
    ("paper law, two_link_tuned gains", "paper", "two_link_tuned", 2e-5, IDEAL),
    ("paper law, printed gains", "paper", "paper", 1e-3, IDEAL),
    ("per-joint law, panda_1khz gains", "per_joint", "panda_1khz", 1e-3, IDEAL),
    ("per-joint law, panda_1khz gains", "per_joint", "panda_1khz", 5e-4, IDEAL),
    ("per-joint law, panda_1khz gains", "per_joint", "panda_1khz", 1e-4, IDEAL),
    # the same 1 kHz runs on a realistic plant the controller does not know
    ("paper law, two_link_tuned gains", "paper", "two_link_tuned", 1e-3, REAL),
    ("per-joint law, panda_1khz gains", "per_joint", "panda_1khz", 1e-3, REAL),
]


def _run(args):
    label, law, preset, dt, plant = args
    sc = panda_fault_scenario(dt=dt, law=law, gains=getattr(DSMCGains, preset)())
    if plant == REAL:
        true_arm = payload_at(sc.robot, "panda_link7", 1.5, com=(0.0, 0.0, 0.05))
        sc = sc.realistic(franka_like(seed=0), plant=true_arm)
    t0 = time.perf_counter()
    try:
        res = sc.run()
    except DivergenceError as exc:
        return args, None, str(exc), time.perf_counter() - t0
    return args, res, None, time.perf_counter() - t0


def _row(args, res, err, wall):
    label, law, preset, dt, plant = args
    rate = f"{1 / dt / 1000:g} kHz"
    if err is not None:
        msg = err.replace("simulation ", "").replace("|", "\\|")
        return f"| {label} | {plant} | {rate} | {msg} | | | | | {wall:.1f} |"
    end = res.t[-1]
    before = res.max_error(0.0, FAULT_TIME).max()
    after = res.max_error(end - 2.0, end)
    ft = res.fault_tolerance_time("panda_joint2", position_band=0.01, speed_band=math.inf)
    ratio = (np.abs(res.tau_cmd) / res.robot.effort_limit).max(axis=0)
    chat = res.chattering_index(end - 2.0, end).max()
    return (
        f"| {label} | {plant} | {rate} | {before:.4f} | {after.max():.4f} (joint "
        f"{int(np.argmax(after)) + 1}) | {ft:.2f} | {ratio.max():.2f} (joint "
        f"{int(np.argmax(ratio)) + 1}) | {chat:.3g} | {wall:.1f} |"
    )


def _figures(res, out: Path) -> list[Path]:
    from ftc_pin.plots import plot_errors, plot_torques, pyplot

    plt = pyplot()
    out.mkdir(parents=True, exist_ok=True)
    files = []
    fig = plot_errors(
        [res],
        labels=["per-joint law, 1 kHz"],
        position_band=0.01,
        title="Panda, 50 % loss on joint 2 at 3 s: |q - q_d| per joint",
    )
    p = out / "panda_errors_per_joint_1khz.png"
    fig.savefig(p)
    plt.close(fig)
    files.append(p)
    fig = plot_torques(
        [res],
        labels=["per-joint law, 1 kHz"],
        smoothing=0.02,
        title="Panda: commanded torque (effort limits 87 / 12 N m)",
    )
    p = out / "panda_torques_per_joint_1khz.png"
    fig.savefig(p)
    plt.close(fig)
    files.append(p)
    return files


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--doc", default="docs/panda.md")
    ap.add_argument("--figures", default="docs/panda")
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    args = ap.parse_args()
    t0 = time.perf_counter()
    runs = sorted(RUNS, key=lambda r: r[3])
    outs: list = [None] * len(runs)
    for i, out in run_all(_run, runs, workers=args.workers, desc="panda comparison"):
        outs[i] = out
    outs.sort(key=lambda o: RUNS.index(o[0]))
    rows = [_row(*o) for o in outs]
    table = (
        "| law and gains | plant | control rate | max abs z before the fault [rad] | max abs z, "
        "last 2 s [rad] | joint 2 back within 0.01 rad after [s] | peak abs tau / effort limit "
        "| chattering, last 2 s [N m/s] | wall [s] |\n|---|---|---|---|---|---|---|---|---|\n"
        + "\n".join(rows)
        + f"\n\nWall time {time.perf_counter() - t0:.0f} s on {os.cpu_count()} cores "
        "(`python scripts/panda_comparison.py`).\n"
    )
    best = next(o for o in outs if o[0][1] == "per_joint" and o[0][3] == 1e-3 and o[0][4] == IDEAL)
    if best[1] is not None:
        _figures(best[1], Path(args.figures))
    doc = Path(args.doc)
    text = doc.read_text()
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    doc.write_text(head + BEGIN + "\n" + table + END + tail)
    print(table)


if __name__ == "__main__":
    main()
