"""The held-out evaluation and its report: every controller on the test cases, judged while moving.

Counts and rates are over the physically recoverable faulted runs only (the
feasibility oracle); infeasible faults and healthy runs are reported apart.
Every median and worst case includes the aborted, diverged and failed runs
(their errors count as :data:`~ftc_pin.studies.benchmark.evaluate.DIVERGED_RAD`).
Rates and medians come with seeded 95 % percentile-bootstrap intervals;
controllers are compared pairwise on the same runs (exact McNemar test on
recovered, Wilcoxon signed-rank test on the RMS error during motion).

A fault whose verdict flips when it is run again with another noise seed
(:data:`~ftc_pin.studies.benchmark.cases.FRAGILE_SEED_OFFSET`) is *fragile*:
it is counted as in the first run and reported, per controller, as fragile.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ...analysis.stats import bootstrap, paired
from ..runner import run_all
from .cases import FRAGILE_SEED_OFFSET, cases
from .evaluate import DIVERGED_RAD, run_case
from .families import FAMILIES

__all__ = ["ALPHA", "evaluate_all", "pairwise", "summarize"]

#: the significance level of the paired tests
ALPHA = 0.05


def evaluate_all(
    presets: Mapping[tuple[str, str, str], Mapping[str, float]],
    robots: Sequence[str],
    plants: Sequence[str],
    *,
    controllers: Sequence[str] | None = None,
    transfer_plants: Sequence[str] = (),
    untuned: bool = False,
    fragile: bool = True,
    workers: int | None = None,
    scheduler: str | None = None,
    scheduler_timeout: float = 10.0,
    progress: bool | None = None,
) -> list[dict[str, Any]]:
    """Rows of every controller on every test case.

    Args:
        presets: ``{(robot, plant, controller): params}`` from the tuning.
        plants: the tuning plants: each controller runs with its preset for that plant.
        transfer_plants: also run on these with the presets tuned on ``plants[0]``
            (labelled ``"tuned on <plant>"``).
        untuned: also run every controller's ``for_robot`` design (labelled untuned).
        fragile: rerun every faulted test case of the tuning plants with its noise
            seed moved by :data:`FRAGILE_SEED_OFFSET` (rows with ``rerun = True``; not on
            the ideal plant, which has no noise).
        workers, scheduler, scheduler_timeout: local processes, or a Dask cluster
            (:class:`~ftc_pin.studies.runner.Runner`); the rows are the same.
    """
    names = list(controllers or FAMILIES)
    items: list[tuple[str, dict, Any, str, bool]] = []
    for r in robots:
        for p in [*plants, *transfer_plants]:
            source = p if p in plants else plants[0]
            label = "tuned" if p in plants else f"tuned on {source}"
            for c in cases(r, p, "test"):
                for n in names:
                    if (r, source, n) in presets:
                        params = dict(presets[(r, source, n)])
                        items.append((n, params, c, label, False))
                        if fragile and p in plants and p != "ideal" and c.joint is not None:
                            again = replace(c, seed=c.seed + FRAGILE_SEED_OFFSET)
                            items.append((n, params, again, label, True))
                    if untuned:
                        items.append((n, {}, c, "untuned (for_robot)", False))
    rows: list[dict[str, Any]] = [{}] * len(items)
    jobs = [(n, params, c) for n, params, c, _, _ in items]
    costs = [c.cost() for _, _, c in jobs]
    for i, row in run_all(
        run_case,
        jobs,
        workers=workers,
        scheduler=scheduler,
        scheduler_timeout=scheduler_timeout,
        desc="held-out",
        progress=progress,
        cost=costs,
    ):
        row["tuning"] = items[i][3]
        row["rerun"] = items[i][4]
        row["params"] = json.dumps(items[i][1], sort_keys=True)
        rows[i] = row
    return rows


def _key(r: Mapping[str, Any]) -> tuple:
    return (r["robot"], r["plant"], r["joint"], r["factor"], r["onset"], r["path"], r["payload"])


def _median(x: Sequence[float]) -> float:
    return float(np.median(x)) if len(x) else math.nan


def _err(r: Mapping[str, Any], col: str = "rms_motion") -> float:
    """A row's error, a failed run's being the divergence bound."""
    if r["status"] != "ok" or not math.isfinite(float(r[col])):
        return DIVERGED_RAD
    return float(r[col])


def _infeasible(faulted: Sequence[Mapping[str, Any]]) -> list[str]:
    """The infeasible faults, one line per joint and factor, with the largest need."""
    out: dict[tuple[int, float], list[str]] = {}
    for r in faulted:
        if not r["feasible"]:
            out.setdefault((int(r["joint"]), float(r["factor"])), []).append(r["why"])
    return [
        f"joint {j + 1} at e = {f:g} ({len(w)}x, e.g. {w[0].split(': ', 1)[-1]})"
        for (j, f), w in sorted(out.items())
    ]


def summarize(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per robot, plant, controller and tuning: the held-out figures (module docstring)."""
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["robot"], r["plant"], r["controller"], r["tuning"]), []).append(r)
    out = []
    for (robot, plant, ctrl, tuning), g in sorted(groups.items()):
        first = [r for r in g if not r.get("rerun")]
        again = {_key(r): r for r in g if r.get("rerun")}
        faulted = [r for r in first if not r["healthy"]]
        rec = [r for r in faulted if r["feasible"]]
        healthy = [r for r in first if r["healthy"]]
        ok = np.array([bool(r["recovered"]) for r in rec], dtype=float)
        rms = np.array([_err(r) for r in rec])
        worst = np.array([_err(r, "worst_motion") for r in rec])
        fragile = [
            r["case"]
            for r in rec
            if _key(r) in again and bool(again[_key(r)]["recovered"]) != bool(r["recovered"])
        ]
        reflexes: dict[str, int] = {}
        for r in rec:
            if r["status"] == "aborted":
                reflexes[r["reflex"]] = reflexes.get(r["reflex"], 0) + 1
        times = [float(r["recover_time"]) for r in rec if r["recovered"]]

        def share(col: str, runs: Sequence[Mapping[str, Any]] = first) -> float:
            """The median over every run that got that far (the aborted ones too)."""
            return _median([float(r[col]) for r in runs if math.isfinite(float(r[col]))])

        out.append(
            {
                "robot": robot,
                "plant": plant,
                "controller": ctrl,
                "tuning": tuning,
                "recoverable runs": len(rec),
                "infeasible runs": len(faulted) - len(rec),
                "recovered": int(ok.sum()),
                "rate": bootstrap(ok) if ok.size else None,
                "median rms |z| moving [rad]": bootstrap(rms, np.median) if rms.size else None,
                "worst |z| moving [rad]": float(worst.max()) if worst.size else math.nan,
                "median re-entry [s]": _median(times),
                "aborted": sum(r["status"] == "aborted" for r in rec),
                "reflexes": reflexes,
                "diverged": sum(r["status"] == "diverged" for r in rec),
                "failed": sum(r["status"] == "failed" for r in rec),
                "healthy aborted": sum(r["status"] == "aborted" for r in healthy),
                "infeasible aborted": sum(
                    r["status"] == "aborted" for r in faulted if not r["feasible"]
                ),
                "fragile": len(fragile),
                "fragile cases": fragile,
                "reruns": sum(_key(r) in again for r in rec),
                "healthy recovered": f"{sum(bool(r['recovered']) for r in healthy)}/{len(healthy)}",
                "healthy worst |z| [rad]": max(
                    (_err(r, "worst_motion") for r in healthy), default=math.nan
                ),
                "healthy jitter at rest [rad/s]": max(
                    (float(r["jitter_rest"]) if r["status"] == "ok" else math.inf for r in healthy),
                    default=math.nan,
                ),
                "filter active": share("filter_active"),
                "rate-limited": share("rate_limited"),
                "own rate bound": _bound(first),
                "median peak effort": share("peak_effort"),
                "infeasible": _infeasible(faulted),
                "_rec": {_key(r): r for r in rec},
            }
        )
    return out


def _bound(runs: Sequence[Mapping[str, Any]]) -> str:
    """How often a controller's own rate bound acted: in how many runs, and its largest share."""
    shares = [float(r.get("self_limited", math.nan)) for r in runs]
    shares = [x for x in shares if math.isfinite(x)]
    if not shares:
        return "n/a"
    hit = sum(x > 0 for x in shares)
    return f"{hit}/{len(shares)} runs, max {100 * max(shares):.3g} %"


def pairwise(summary: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Every pair of controllers of a robot, plant and tuning, on their common recoverable runs."""
    out = []
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for s in summary:
        groups.setdefault((s["robot"], s["plant"], s["tuning"]), []).append(s)
    for (robot, plant, tuning), g in sorted(groups.items()):
        for i, a in enumerate(g):
            for b in g[i + 1 :]:
                keys = sorted(set(a["_rec"]) & set(b["_rec"]))
                ra = np.array([bool(a["_rec"][k]["recovered"]) for k in keys])
                rb = np.array([bool(b["_rec"][k]["recovered"]) for k in keys])
                ea = np.array([_err(a["_rec"][k]) for k in keys])
                eb = np.array([_err(b["_rec"][k]) for k in keys])
                res = paired(ra, rb, ea, eb)
                out.append(
                    {
                        "robot": robot,
                        "plant": plant,
                        "tuning": tuning,
                        "a": a["controller"],
                        "b": b["controller"],
                        "test": res,
                    }
                )
    return out
