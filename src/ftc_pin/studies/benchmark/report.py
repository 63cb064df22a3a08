"""The held-out evaluation and its report: every controller, tuned and untuned, on the test cases.

Rates are over the physically recoverable faulted runs only (the feasibility
oracle); infeasible faults and healthy runs are reported apart. Each rate and
median comes with a seeded 95 % percentile-bootstrap interval, and the worst
case is given beside the median.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ...analysis.stats import bootstrap
from ..runner import run_all
from .cases import cases
from .evaluate import run_case
from .families import FAMILIES

__all__ = ["evaluate_all", "summarize", "write_report"]


def evaluate_all(
    presets: Mapping[tuple[str, str, str], Mapping[str, float]],
    robots: Sequence[str],
    plants: Sequence[str],
    *,
    controllers: Sequence[str] | None = None,
    untuned: bool = True,
    workers: int | None = None,
    progress: bool | None = None,
) -> list[dict[str, Any]]:
    """Rows of every controller (tuned, and ``for_robot`` untuned) on every test case."""
    names = list(controllers or FAMILIES)
    items = []
    for r in robots:
        for p in plants:
            for c in cases(r, p, "test"):
                for n in names:
                    if (r, p, n) in presets:
                        items.append((n, dict(presets[(r, p, n)]), c, "tuned"))
                    if untuned:
                        items.append((n, {}, c, "untuned (for_robot)"))
    rows: list[dict[str, Any]] = [{}] * len(items)
    jobs = [(n, params, c) for n, params, c, _ in items]
    costs = [c.cost() for _, _, c in jobs]
    for i, row in run_all(
        run_case, jobs, workers=workers, desc="held-out", progress=progress, cost=costs
    ):
        row["tuning"] = items[i][3]
        row["params"] = json.dumps(items[i][1], sort_keys=True)
        rows[i] = row
    return rows


def _median(x: np.ndarray) -> float:
    return float(np.median(x)) if x.size else math.nan


def summarize(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per robot, plant, controller and tuning: the held-out figures (module docstring)."""
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["robot"], r["plant"], r["controller"], r["tuning"]), []).append(r)
    out = []
    for (robot, plant, ctrl, tuning), g in sorted(groups.items()):
        faulted = [r for r in g if not r["healthy"]]
        rec = [r for r in faulted if r["feasible"]]
        healthy = [r for r in g if r["healthy"]]
        ok = np.array([bool(r["recovered"]) for r in rec], dtype=float)
        worst = np.array(
            [r["worst_after"] if r["status"] == "ok" else math.inf for r in rec], dtype=float
        )
        finite = worst[np.isfinite(worst)]
        rate = bootstrap(ok) if ok.size else None
        med = bootstrap(finite, np.median) if finite.size else None
        out.append(
            {
                "robot": robot,
                "plant": plant,
                "controller": ctrl,
                "tuning": tuning,
                "recoverable runs": len(rec),
                "infeasible runs": len(faulted) - len(rec),
                "recovered": int(ok.sum()),
                "rate": rate,
                "median worst |z| after fault [rad]": med,
                "worst |z| after fault [rad]": float(worst.max()) if worst.size else math.nan,
                "diverged": sum(r["status"] == "diverged" for r in g),
                "failed": sum(r["status"] == "failed" for r in g),
                "healthy recovered": f"{sum(bool(r['recovered']) for r in healthy)}/{len(healthy)}",
                "healthy worst |z| [rad]": max(
                    (r["worst_after"] for r in healthy if r["status"] == "ok"), default=math.nan
                ),
                "median peak effort": _median(
                    np.array([r["peak_effort"] for r in rec if r["status"] == "ok"])
                ),
                "median chattering [N m/s]": _median(
                    np.array([r["chattering"] for r in rec if r["status"] == "ok"])
                ),
                "infeasible": sorted({r["why"] for r in faulted if not r["feasible"]}),
            }
        )
    return out


def _fmt(x: Any) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return "-" if math.isnan(x) else (f"{x:.3g}" if math.isfinite(x) else "inf")
    return str(x)


def _table(summary: Sequence[Mapping[str, Any]]) -> list[str]:
    cols = [
        "controller",
        "tuning",
        "recovered",
        "rate",
        "median worst |z| after fault [rad]",
        "worst |z| after fault [rad]",
        "diverged",
        "healthy recovered",
        "healthy worst |z| [rad]",
        "median peak effort",
        "median chattering [N m/s]",
    ]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for s in summary:
        cells = []
        for c in cols:
            v = s[c]
            if c == "recovered":
                v = f"{s['recovered']}/{s['recoverable runs']}"
            cells.append(_fmt(v))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def best_per_group(summary: Sequence[Mapping[str, Any]]) -> dict[tuple[str, str], Mapping]:
    """The best tuned controller per robot and plant: highest rate, then lowest median error."""
    best: dict[tuple[str, str], Mapping] = {}
    for s in summary:
        if s["tuning"] != "tuned" or s["rate"] is None:
            continue
        key = (s["robot"], s["plant"])
        med = s["median worst |z| after fault [rad]"]
        score = (s["rate"].value, -(med.value if med is not None else math.inf))
        if key not in best:
            best[key] = s
            continue
        b = best[key]
        bmed = b["median worst |z| after fault [rad]"]
        if score > (b["rate"].value, -(bmed.value if bmed is not None else math.inf)):
            best[key] = s
    return best


def _med(s: Mapping[str, Any]) -> float:
    m = s["median worst |z| after fault [rad]"]
    return m.value if m is not None else math.inf


def _compare(bf: Mapping[str, Any], bb: Mapping[str, Any]) -> str:
    """One sentence: the best fault-tolerant controller against the best baseline."""
    if bf["recovered"] == 0 and bb["recovered"] == 0:
        return (
            f"**no controller recovers any** of the {bf['recoverable runs']} recoverable faults "
            f"(smallest median worst error: {bb['controller']} {_med(bb):.3g} rad, "
            f"{bf['controller']} {_med(bf):.3g} rad)."
        )
    more = bf["recovered"] - bb["recovered"]
    overlap = not (bf["rate"].low > bb["rate"].high or bb["rate"].low > bf["rate"].high)
    ci = " (the intervals overlap: not a significant difference)" if overlap else ""
    if more < 0 or (more == 0 and _med(bf) > _med(bb)):
        return (
            f"**the simpler controller wins: {bb['controller']}** recovers {bb['recovered']}/"
            f"{bb['recoverable runs']} (rate {bb['rate']}, median worst error "
            f"{_med(bb):.3g} rad) against the best fault-tolerant controller, "
            f"{bf['controller']}, {bf['recovered']}/{bf['recoverable runs']} (rate {bf['rate']}, "
            f"{_med(bf):.3g} rad){ci}."
        )
    return (
        f"**{bf['controller']}** (fault-tolerant) recovers {bf['recovered']}/"
        f"{bf['recoverable runs']} (rate {bf['rate']}, median worst error {_med(bf):.3g} rad) "
        f"against the best baseline, {bb['controller']}, {bb['recovered']}/"
        f"{bb['recoverable runs']} (rate {bb['rate']}, {_med(bb):.3g} rad){ci}."
    )


def _target(bf: Mapping[str, Any], bb: Mapping[str, Any]) -> str:
    every = bf["recovered"] == bf["recoverable runs"]
    more = bf["recovered"] > bb["recovered"]
    lower = _med(bf) < _med(bb)
    parts = [
        f"recovers every recoverable fault: {'yes' if every else 'no'} "
        f"({bf['recovered']}/{bf['recoverable runs']})",
        f"more than the best baseline: {'yes' if more else 'no'} "
        f"({bf['recovered']} against {bb['recovered']})",
        f"lower median worst error: {'yes' if lower else 'no'} "
        f"({_med(bf):.3g} against {_med(bb):.3g} rad)",
    ]
    met = every and more and lower
    return f"target {'**met**' if met else '**not met**'}: " + "; ".join(parts)


def _no_recovery_note(robot: str, rows: Sequence[Mapping[str, Any]]) -> str | None:
    """For a robot where no run recovered: which band fails, and the lightest joint's inertia."""
    from ...control.workspace import workspace_stats
    from .cases import model_of

    mine = [r for r in rows if r["robot"] == robot and r["status"] == "ok"]
    if not mine or any(r["recovered"] for r in mine):
        return None
    inside = sum(float(r["worst_after"]) <= 0.02 for r in mine)
    m = model_of(robot)
    h = np.asarray(workspace_stats(m).h_max)
    j = int(np.argmin(h))
    return (
        f"On the {robot} no run recovers, healthy ones included. In {inside} of its {len(mine)} "
        "completed runs the position error stays inside the 0.02 rad band: what fails there is "
        f"the speed band (|z'| <= 0.5 rad/s). Its lightest joint, {m.joint_names[j]!r}, has at "
        f"most {h[j]:.2g} kg m^2 of inertia over the workspace, so the benchmark's 0.2 N m "
        f"disturbance alone accelerates it at up to {0.2 / h[j]:.0f} rad/s^2, and the "
        "controllers' switching and feedback make it jitter faster than the band allows: the "
        "scenario, more than the faults, defeats every controller there."
    )


def write_report(
    summary: Sequence[Mapping[str, Any]],
    presets_doc: Mapping[str, Any],
    path: str | Path,
    *,
    command: str,
    timing: Mapping[str, float],
    rows: Sequence[Mapping[str, Any]] | None = None,
    provenance: str = "",
) -> Path:
    """Write the benchmark page: verdict first, then one table per robot and plant.

    ``provenance``: the line that says which code and plan the rows come from
    (:func:`ftc_pin.studies.provenance.stamp`), printed under the command.
    """
    path = Path(path)
    ftc = {n for n, f in FAMILIES.items() if f.passive_ftc or f.active}
    tuned = [s for s in summary if s["tuning"] == "tuned"]
    groups = sorted({(s["robot"], s["plant"]) for s in tuned})
    wall = ", ".join(f"{k[:-2]} {v / 60:.0f} min" for k, v in timing.items()) or "not recorded"
    lines = [
        "# Fair benchmark: tuned controllers on held-out, physically recoverable faults",
        "",
        "<!-- generated: edit src/ftc_pin/studies/benchmark/report.py, not this file -->",
        "",
        f"Regenerate with `{command}` (wall time on this 2-core machine: {wall}).",
        "",
        *([provenance, ""] if provenance else []),
        "## Verdict",
        "",
    ]
    for robot, plant in groups:
        group = [s for s in tuned if (s["robot"], s["plant"]) == (robot, plant)]
        bf = best_per_group([s for s in group if s["controller"] in ftc]).get((robot, plant))
        bb = best_per_group([s for s in group if s["controller"] not in ftc]).get((robot, plant))
        if bf is None or bb is None:
            continue
        lines.append(f"- **{robot}, {plant} plant** (tuned): " + _compare(bf, bb))
        if plant == "realistic" and robot == "panda":
            lines.append("  - the project's target on this benchmark: " + _target(bf, bb) + ".")
    untuned_only = sorted({(s["robot"], s["plant"]) for s in summary} - set(groups))
    for robot, plant in untuned_only:
        group = [x for x in summary if (x["robot"], x["plant"]) == (robot, plant) and x["rate"]]
        if not group:
            continue
        bf = best_per_group([dict(x, tuning="tuned") for x in group if x["controller"] in ftc]).get(
            (robot, plant)
        )
        bb = best_per_group(
            [dict(x, tuning="tuned") for x in group if x["controller"] not in ftc]
        ).get((robot, plant))
        if bf is None or bb is None:
            continue
        lines.append(
            f"- {robot}, {plant} plant (**untuned**: every controller's `for_robot` design, "
            "no tuning budget): " + _compare(bf, bb)
        )
    robots = sorted({s["robot"] for s in summary})
    notes = [n for n in (_no_recovery_note(r, rows or []) for r in robots) if n]
    if notes:
        lines += [""] + notes
    lines += [
        "",
        "Rates are over the recoverable faulted test runs; brackets are 95 % bootstrap "
        "intervals (2000 resamples, seeded). With a dozen runs per cell the intervals are "
        "wide: differences inside them are not evidence.",
        "",
        "## How the comparison is made",
        "",
        "- Scenarios: `ftc_pin.studies.benchmark.cases` (robots, plants, the disjoint "
        "training and test sets). Faults are loss-of-effectiveness steps.",
        "- Every controller starts from its `for_robot` design and is tuned by the same "
        "procedure: "
        + presets_doc["provenance"]["optimiser"]
        + "; budget: "
        + presets_doc["provenance"]["budget"]
        + "; objective: "
        + presets_doc["provenance"]["objective"]
        + ".",
        "- The untuned rows are the `for_robot` configurations, labelled as such.",
        "- Metrics use the true state; recovered = every joint back in |z| <= 0.02 rad and "
        "|z'| <= 0.5 rad/s for good, for at least the last 1 s of the run (the speed band "
        "is wide because of the realistic plant's velocity noise; see "
        "`ftc_pin.studies.benchmark.evaluate`).",
        "- A fault counts only if it is physically recoverable: inverse dynamics of the "
        "reference on the true plant must fit within 0.8 e tau_max on the faulted joint "
        "(`ftc_pin.analysis.feasibility`). Infeasible ones are listed below each table.",
        "",
    ]
    for robot, plant in sorted({(s["robot"], s["plant"]) for s in summary}):
        group = [s for s in summary if (s["robot"], s["plant"]) == (robot, plant)]
        group.sort(key=lambda s: (s["tuning"] != "tuned", s["controller"]))
        lines += [f"## {robot}, {plant} plant", ""] + _table(group) + [""]
        why = sorted({w for s in group for w in s["infeasible"]})
        if why:
            lines += ["Infeasible (not counted): " + "; ".join(why), ""]
    lines += ["## Tuned parameters", "", "```json", json.dumps(presets_doc, indent=1), "```", ""]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))
    return path
