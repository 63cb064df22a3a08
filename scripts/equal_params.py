"""Is the fault-tolerant family favoured by its six tuned parameters? (issue 18, item 5)

The benchmark tunes 6 parameters of the DSMC per joint + observer (omega, rho,
beta, K0, layer, K_O), 3 of the SMC and 2 of CTC-PD and CTC-PID. Here the
fault-tolerant family is tuned on **two** parameters only: omega, the bandwidth
scale every family tunes, and K_O, its observer's gain. The other four stay at
their ``for_robot`` values. The procedure is the benchmark's own
(:func:`ftc_pin.studies.benchmark.tune.tune`): the same training set, objective,
optimiser, boxes and stopping rule (``tune.PATIENCE``, ``MIN_TRIALS``, ``TRIALS``,
``SEEDS``: 3 optimiser seeds; stop when the best cost has not improved for 20
trials, after at least 30 and at most 100). The preset is then judged on the
benchmark's faithful-plant test set. It is compared pairwise with the rows that
``ftc-pin benchmark`` wrote to ``benchmark-out/held_out.csv``. Those rows must
be sealed by this same code; the script refuses stale rows.

    ftc-pin benchmark --doc docs/benchmark.md --out benchmark-out   # first
    python scripts/equal_params.py          # about 10 min on 2 cores

It writes ``equal-params-out/`` (the trials, ``presets.json`` and ``held_out.csv``,
out of git) and prints the comparison.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np

from ftc_pin.analysis.stats import paired
from ftc_pin.studies.benchmark import tune as tuning
from ftc_pin.studies.benchmark.cases import cases
from ftc_pin.studies.benchmark.evaluate import BANDS, DIVERGED_RAD, run_case
from ftc_pin.studies.benchmark.families import family
from ftc_pin.studies.provenance import code_identity
from ftc_pin.studies.runner import Runner

FTC = "DSMC per joint + observer"
KEEP = ("omega", "K_O")
ROBOT, PLANT = "panda", "faithful"


def _two_parameter_family(name: str):
    """The benchmark's family, the FTC's box cut to :data:`KEEP` (the tuner's view only).

    The workers build the controller from the real family, whose defaults (the
    ``for_robot`` point) fill the parameters that are not tuned.
    """
    fam = _real_family(name)
    if name != FTC:
        return fam
    return dataclasses.replace(fam, space={k: fam.space[k] for k in KEEP})


_real_family = tuning.family


def _published(folder: Path) -> dict[str, dict[str, dict]]:
    """``{controller: {case: row}}`` of the benchmark's tuned faithful test rows."""
    seal = json.loads((folder / "held_out.json").read_text())
    mine = code_identity()[1]
    if seal["code_digest"] != mine:
        sys.exit(
            f"{folder}/held_out.csv was computed by source {seal['code_digest'][:12]}, "
            f"not by this code ({mine[:12]}): rerun ftc-pin benchmark first"
        )
    out: dict[str, dict[str, dict]] = {}
    with open(folder / "held_out.csv", newline="") as f:
        for r in csv.DictReader(f):
            if r["plant"] == PLANT and r["tuning"] == "tuned" and r["rerun"] == "False":
                out.setdefault(r["controller"], {})[r["case"]] = r
    return out


def _err(r: dict) -> float:
    v = float(r["rms_motion"]) if r["rms_motion"] != "" else math.nan
    return DIVERGED_RAD if r["status"] != "ok" or not math.isfinite(v) else v


def misses(by_case: dict[str, dict], feasible: list[str]) -> str:
    """Which recoverable faults a row set misses: the position band, the paths."""
    out = [by_case[k] for k in feasible if by_case[k]["recovered"] != "True"]
    inside = sum(r["status"] == "ok" and float(r["worst_motion"]) <= BANDS[0] for r in out)
    paths: dict[str, int] = {}
    for r in out:
        paths[r["path"]] = paths.get(r["path"], 0) + 1
    return (
        f"its {len(out)} misses: {inside} within the {BANDS[0]:g} rad position band throughout "
        f"(they miss the {BANDS[1]:g} rad/s speed band); by path {dict(sorted(paths.items()))}"
    )


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bench", default="benchmark-out", help="the benchmark's output folder")
    ap.add_argument("--out", default="equal-params-out", help="this study's folder")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    published = _published(Path(args.bench))

    tuning.family = _two_parameter_family
    try:
        doc = tuning.tune(
            [ROBOT],
            [PLANT],
            args.out,
            controllers=[FTC],
            trials=tuning.TRIALS,
            seeds=tuning.SEEDS,
            patience=tuning.PATIENCE,
            min_trials=tuning.MIN_TRIALS,
            workers=args.workers,
            command="python scripts/equal_params.py",
        )
    finally:
        tuning.family = _real_family
    preset = doc["presets"][0]
    print(f"{FTC} tuned on {', '.join(KEEP)}: {preset['params']} (cost {preset['cost']:.4g})")
    for s in preset["seeds"]:
        print(f"  seed {s['seed']}: {s['trials']} trials, cost {s['cost']:.4g}, {s['params']}")

    test = cases(ROBOT, PLANT, "test")
    jobs = [(FTC, preset["params"], c) for c in test]
    rows: list[dict] = [{}] * len(jobs)
    with Runner(workers=args.workers) as runner:
        for i, row in runner.map(run_case, jobs, cost=lambda j: j[2].cost(), desc="judge"):
            rows[i] = row
    with open(Path(args.out) / "held_out.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=[k for k in rows[0] if k != "wall_time"])
        w.writeheader()
        w.writerows([{k: v for k, v in r.items() if k != "wall_time"} for r in rows])

    mine = {r["case"]: {k: str(v) for k, v in r.items()} for r in rows}
    feasible = [
        c.label for c in test if c.joint is not None and mine[c.label]["feasible"] == "True"
    ]
    healthy = [c.label for c in test if c.joint is None]
    print(
        f"\n{len(feasible)} recoverable test faults, {len(healthy)} healthy runs (faithful plant)"
    )
    print("| controller | tuned parameters | recovered | healthy | median RMS [rad] | worst |")
    print("|---|---|---|---|---|---|")
    table = {f"{FTC}, 2 parameters": mine, **published}
    counts = {name: len(family(name).space) for name in published}
    counts[f"{FTC}, 2 parameters"] = 2
    for name, by_case in table.items():
        rec = sum(by_case[k]["recovered"] == "True" for k in feasible)
        ok = sum(by_case[k]["recovered"] == "True" for k in healthy)
        e = np.array([_err(by_case[k]) for k in feasible])
        print(
            f"| {name} | {counts.get(name, '?')} | {rec}/{len(feasible)} | {ok}/{len(healthy)} "
            f"| {np.median(e):.3g} | {e.max():.3g} |"
        )
    print(misses(mine, feasible))
    print("\nPaired on the recoverable faults (exact McNemar on recovered, Wilcoxon on RMS):")
    for name, by_case in published.items():
        ra = np.array([mine[k]["recovered"] == "True" for k in feasible])
        rb = np.array([by_case[k]["recovered"] == "True" for k in feasible])
        ea = np.array([_err(mine[k]) for k in feasible])
        eb = np.array([_err(by_case[k]) for k in feasible])
        t = paired(ra, rb, ea, eb)
        print(
            f"  2-parameter FTC vs {name}: only FTC {t.only_a}, only {name} {t.only_b}, "
            f"McNemar p = {t.p_mcnemar:.3g}; Wilcoxon p = {t.p_wilcoxon:.3g}"
        )


if __name__ == "__main__":
    main()
