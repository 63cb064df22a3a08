"""How robust is DSMCGains.two_link_tuned() to each gain and to the time step?

Runs the paper's four cases for the documented gains, for each gain scaled down
and up one at a time, and for other control periods, and counts how many of
Table 1's 18 numeric claims hold (same definitions as ``ftc-pin reproduce``).
Writes the table into docs/gains.md between the markers.

    python scripts/gain_robustness.py            # about 10 minutes on 2 cores
"""

from __future__ import annotations

import argparse
import math
import os
import time
from dataclasses import replace
from pathlib import Path

from ftc_pin.control.gains import DSMCGains
from ftc_pin.exceptions import DivergenceError
from ftc_pin.studies.paper.cases import PAPER_CASES, TABLE1_CLAIMS, claim_met
from ftc_pin.studies.paper.reproduce import (
    QUANTITIES,
    ReproductionSettings,
    evaluate,
    run_paper_case,
)
from ftc_pin.studies.runner import run_all

BASE = DSMCGains.two_link_tuned()
BEGIN, END = "<!-- robustness:begin -->", "<!-- robustness:end -->"


def variants() -> list[tuple[str, DSMCGains, float]]:
    dt = ReproductionSettings().dt
    out = [("documented gains", BASE, dt)]
    for name, factors in (
        ("l", (0.5, 2.0)),
        ("rho1", (0.5, 1.5)),  # rho1 x 2 = rho2 is not allowed
        ("rho2", (0.75, 2.0)),
        ("mu", (0.5, 2.0)),
        ("beta", (0.5, 2.0)),
        ("eps", (0.5, 2.0)),
    ):
        for f in factors:
            out.append((f"{name} x {f:g}", BASE.replace(**{name: getattr(BASE, name) * f}), dt))
    for f in (0.5, 2.0):
        out.append(
            (
                f"lambda1, lambda2 x {f:g}",
                BASE.replace(lambda1=BASE.lambda1 * f, lambda2=BASE.lambda2 * f),
                dt,
            )
        )
    for d in (2e-4, 5e-5, 2.5e-5):
        out.append((f"dt = {d:g} s", BASE, d))
    return out


def _job(args):
    label, gains, dt, case = args
    settings = replace(ReproductionSettings(), dt=dt)
    try:
        res = run_paper_case(case, gains, settings)
    except DivergenceError as exc:
        return label, case, None, str(exc)
    return label, case, evaluate(res, case, label, settings), None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--doc", default="docs/gains.md")
    ap.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    vs = variants()
    jobs = [(label, g, dt, case) for label, g, dt in vs for case in PAPER_CASES]
    jobs.sort(key=lambda j: j[2])  # smallest dt (longest) first
    got: dict[tuple[str, int], tuple[object, str | None]] = {}
    for _, (label, case, outcome, err) in run_all(
        _job, jobs, workers=args.workers, desc="robustness"
    ):
        got[(label, case)] = (outcome, err)
    rows = []
    for label, _, _ in vs:
        met = total = 0
        failed = []
        worst = math.inf
        for case in PAPER_CASES:
            outcome, err = got[(label, case)]
            for j in (0, 1):
                for qi, qty in enumerate(QUANTITIES):
                    claim = TABLE1_CLAIMS[case][j][qi]
                    if claim is None:
                        continue
                    total += 1
                    if err is not None:
                        failed.append(f"case {case} diverged")
                        worst = -math.inf
                        continue
                    val = outcome.times[j][qi]
                    ok = claim_met(claim, val)
                    met += bool(ok)
                    worst = min(worst, claim - val)
                    if not ok:
                        v = "never" if math.isinf(val) else f"{val:.2f} s"
                        failed.append(f"c{case} link {j + 1} {qty} {v} > {claim:g} s")
        failed = list(dict.fromkeys(failed))
        margin = "-" if not math.isfinite(worst) else f"{worst:.2f}"
        rows.append(f"| {label} | {met}/{total} | {margin} | {'; '.join(failed) or ''} |")
    table = (
        "| variant | claims met | smallest margin [s] | claims failed |\n|---|---|---|---|\n"
        + "\n".join(rows)
        + f"\n\nWall time {time.perf_counter() - t0:.0f} s on {os.cpu_count()} cores "
        "(`python scripts/gain_robustness.py`).\n"
    )
    doc = Path(args.doc)
    text = doc.read_text()
    if BEGIN not in text or END not in text:
        raise SystemExit(f"{doc}: markers {BEGIN} / {END} not found")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    doc.write_text(head + BEGIN + "\n" + table + END + tail)
    print(table)


if __name__ == "__main__":
    main()
