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
    for i, row in run_all(run_case, jobs, workers=workers, desc="held-out", progress=progress):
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


def write_report(
    summary: Sequence[Mapping[str, Any]],
    presets_doc: Mapping[str, Any],
    path: str | Path,
    *,
    command: str,
    wall_time: float,
) -> Path:
    """Write the benchmark page: verdict first, then one table per robot and plant."""
    path = Path(path)
    best = best_per_group(summary)
    ftc = {n for n, f in FAMILIES.items() if f.passive_ftc or f.active}
    lines = [
        "# Fair benchmark: tuned controllers on held-out, physically recoverable faults",
        "",
        "<!-- generated: edit src/ftc_pin/studies/benchmark/report.py, not this file -->",
        "",
        f"Regenerate with `{command}` (wall time {wall_time / 60:.0f} min on this machine).",
        "",
        "## Verdict",
        "",
    ]
    for (robot, plant), s in sorted(best.items()):
        med = s["median worst |z| after fault [rad]"]
        group = [x for x in summary if (x["robot"], x["plant"]) == (robot, plant)]
        best_ftc = best_per_group([x for x in group if x["controller"] in ftc])
        bf = best_ftc.get((robot, plant))
        kind = "a fault-tolerant controller" if s["controller"] in ftc else "a baseline"
        line = (
            f"- **{robot}, {plant} plant**: best tuned controller **{s['controller']}** ({kind}): "
            f"recovers {s['recovered']}/{s['recoverable runs']} recoverable faults, rate "
            f"{s['rate']}, median worst error after the fault {med} rad."
        )
        if bf is not None and bf is not s:
            line += (
                f" Best fault-tolerant controller: {bf['controller']}, "
                f"{bf['recovered']}/{bf['recoverable runs']}, "
                f"rate {bf['rate']}."
            )
        lines.append(line)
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
