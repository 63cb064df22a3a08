"""How much each benchmark family leans on its own torque-rate bound (the README's medians).

Reads the held-out rows of a benchmark run (``benchmark-out/held_out.csv``, written by
``ftc-pin benchmark --out benchmark-out``) and prints, per plant and controller, over the
first runs (not the fragility reruns): the median, 90th percentile and largest share of
periods in which the controller's own rate bound changed its command (column
``self_limited``), its median on the healthy runs, and the largest wire-torque rate.

    python scripts/bound_shares.py [benchmark-out/held_out.csv]
"""

from __future__ import annotations

import sys

import pandas as pd


def main(path: str = "benchmark-out/held_out.csv") -> int:
    d = pd.read_csv(path)
    d = d[~d["rerun"].astype(bool)]
    for (plant, ctrl), g in d.groupby(["plant", "controller"]):
        s = 100 * g["self_limited"]
        h = 100 * g.loc[g["healthy"].astype(bool), "self_limited"]
        print(
            f"{plant:>16} {ctrl:>26}: {len(g)} runs, bound acted in {(s > 0).sum()}; share of "
            f"periods median {s.median():.1f} %, p90 {s.quantile(0.9):.1f} %, max {s.max():.1f} %; "
            f"healthy median {h.median():.1f} %; largest wire rate {g['max_rate'].max():.0f} N m/s"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
