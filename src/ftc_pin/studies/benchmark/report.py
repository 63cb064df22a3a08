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
from pathlib import Path
from typing import Any

import numpy as np

from ...analysis.stats import Paired, bootstrap, paired
from ..runner import run_all
from .cases import FRAGILE_SEED_OFFSET, cases
from .curves import tuning_figure, tuning_table
from .evaluate import BANDS, DIVERGED_RAD, run_case
from .families import FAMILIES

__all__ = ["ALPHA", "evaluate_all", "pairwise", "summarize", "tuning_figure", "write_report"]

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
        run_case, jobs, workers=workers, desc="held-out", progress=progress, cost=costs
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
                "median peak effort": share("peak_effort"),
                "infeasible": _infeasible(faulted),
                "_rec": {_key(r): r for r in rec},
            }
        )
    return out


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


def _fmt(x: Any) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return "-" if math.isnan(x) else (f"{x:.3g}" if math.isfinite(x) else "inf")
    if isinstance(x, dict):
        return ", ".join(f"{k} {v}" for k, v in sorted(x.items())) or "none"
    return str(x)


_COLS = (
    "controller",
    "recovered",
    "rate",
    "median rms |z| moving [rad]",
    "worst |z| moving [rad]",
    "median re-entry [s]",
    "aborted",
    "reflexes",
    "diverged",
    "fragile",
    "healthy recovered",
    "healthy aborted",
    "infeasible aborted",
    "healthy worst |z| [rad]",
    "healthy jitter at rest [rad/s]",
    "filter active",
    "rate-limited",
)


def _table(summary: Sequence[Mapping[str, Any]]) -> list[str]:
    lines = ["| " + " | ".join(_COLS) + " |", "|" + "---|" * len(_COLS)]
    for s in summary:
        cells = []
        for c in _COLS:
            v = s[c]
            if c == "recovered":
                v = f"{s['recovered']}/{s['recoverable runs']}"
            cells.append(_fmt(v))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _score(s: Mapping[str, Any]) -> tuple[float, float]:
    med = s["median rms |z| moving [rad]"]
    return (s["recovered"], -(med.value if med is not None else math.inf))


def best_of(group: Sequence[Mapping[str, Any]]) -> Mapping[str, Any] | None:
    """The best controller of a group: most recovered, then the lowest median RMS error."""
    return max(group, key=_score, default=None)


def _med(s: Mapping[str, Any]) -> float:
    m = s["median rms |z| moving [rad]"]
    return m.value if m is not None else math.inf


def _pair(pairs: Sequence[Mapping[str, Any]], a: str, b: str, where: tuple) -> Paired | None:
    for p in pairs:
        if (p["robot"], p["plant"], p["tuning"]) != where:
            continue
        if (p["a"], p["b"]) == (a, b):
            return p["test"]
        if (p["a"], p["b"]) == (b, a):
            t = p["test"]
            return replace(t, only_a=t.only_b, only_b=t.only_a, median_diff=-t.median_diff)
    return None


def _verdict(
    bf: Mapping[str, Any], bb: Mapping[str, Any], test: Paired | None, target: bool
) -> list[str]:
    """The verdict lines of one robot and plant: the simpler controller first when it wins."""
    sig_m = test is not None and test.p_mcnemar < ALPHA
    sig_w = test is not None and test.p_wilcoxon < ALPHA
    ftc_wins = _score(bf) > _score(bb)
    if not ftc_wins:
        head = (
            f"**The simpler controller wins: {bb['controller']}** recovers {bb['recovered']}/"
            f"{bb['recoverable runs']} (median RMS error while moving {_med(bb):.3g} rad) "
            f"against the best fault-tolerant controller, {bf['controller']}, "
            f"{bf['recovered']}/{bf['recoverable runs']} ({_med(bf):.3g} rad)"
        )
    else:
        head = (
            f"**{bf['controller']}** (fault-tolerant) recovers {bf['recovered']}/"
            f"{bf['recoverable runs']} (median RMS error while moving {_med(bf):.3g} rad) "
            f"against the best tuned baseline, {bb['controller']}, {bb['recovered']}/"
            f"{bb['recoverable runs']} ({_med(bb):.3g} rad)"
        )
    if test is None:
        lines = [f"{head}; no paired runs."]
    else:
        better = bf["controller"] if test.median_diff < 0 else bb["controller"]
        lines = [
            f"{head}. Recovered: the difference is "
            f"{'significant' if sig_m else '**not significant**'} at {ALPHA:g} (exact McNemar "
            f"p = {test.p_mcnemar:.3g}: {test.only_a} runs only {bf['controller']} recovers, "
            f"{test.only_b} only {bb['controller']}). RMS error while moving: "
            + (
                f"lower for {better}, significant (Wilcoxon p = {test.p_wilcoxon:.3g}, median "
                f"paired difference {test.median_diff:+.3g} rad)"
                if sig_w
                else f"**no significant difference** (Wilcoxon p = {test.p_wilcoxon:.3g})"
            )
            + "."
        ]
    if target:
        every = bf["recovered"] == bf["recoverable runs"]
        more = bf["recovered"] > bb["recovered"]
        lower = _med(bf) < _med(bb)
        no_reflex = bf["aborted"] == 0 and bf["healthy aborted"] == 0
        met = every and more and lower and no_reflex and sig_m
        parts = [
            f"recovers every recoverable fault: {'yes' if every else 'no'} "
            f"({bf['recovered']}/{bf['recoverable runs']})",
            f"more than the best tuned baseline: {'yes' if more else 'no'} "
            f"({bf['recovered']} against {bb['recovered']})",
            f"lower median error while moving: {'yes' if lower else 'no'} "
            f"({_med(bf):.3g} against {_med(bb):.3g} rad)",
            f"trips no reflex: {'yes' if no_reflex else 'no'} ({bf['aborted']} aborted "
            f"recoverable runs: {_fmt(bf['reflexes'])}; {bf['healthy aborted']} aborted healthy "
            "runs)",
            f"significant (McNemar): {'yes' if sig_m else 'no'}",
        ]
        lines.append(
            f"The project's target is **{'met' if met else 'not met'}**: " + "; ".join(parts) + "."
        )
    return lines


def write_report(
    summary: Sequence[Mapping[str, Any]],
    presets_doc: Mapping[str, Any],
    path: str | Path,
    *,
    command: str,
    timing: Mapping[str, float],
    rows: Sequence[Mapping[str, Any]] | None = None,
    provenance: str = "",
    figure: str | None = None,
) -> Path:
    """Write the benchmark page: definitions and verdict first, then the tables and the tuning.

    ``provenance``: the line that says which code and plan the rows come from
    (:func:`ftc_pin.studies.provenance.stamp`), printed under the command;
    ``figure``: the tuning curves' image, relative to the page.
    """
    path = Path(path)
    ftc = {n for n, f in FAMILIES.items() if f.passive_ftc or f.active}
    pairs = pairwise(summary)
    wall = ", ".join(f"{k[:-2]} {v / 60:.0f} min" for k, v in timing.items()) or "not recorded"
    where_all = sorted({(s["robot"], s["plant"], s["tuning"]) for s in summary})
    lines = [
        "# Benchmark v2: tuned controllers judged while the arm moves, by the robot's rules",
        "",
        "<!-- generated: edit src/ftc_pin/studies/benchmark/report.py, not this file -->",
        "",
        f"Regenerate with `{command}` (wall time on this 2-core machine: {wall}).",
        "",
        *([provenance, ""] if provenance else []),
        "## Definitions",
        "",
        f"- **Recovered**: from some time on, every joint within |z| <= {BANDS[0]:g} rad *and* "
        f"the paper's |z'| <= {BANDS[1]:g} rad/s, while the reference still moves, until the "
        "motion ends, entered at least 0.5 s before it (healthy runs: from 0.5 s). Errors are "
        "on the true state.",
        "- **Aborted**: the robot's rules stopped the run (a reflex: torque rate over "
        "1000 N m/s after libfranka's 100 Hz command low-pass, torque past its limit, joint "
        "speed or position past its limit). **Diverged**: a runaway state, or |z| > "
        f"{DIVERGED_RAD:g} rad at any time. Both are failures, and every median and worst "
        f"case below counts them, with an error of {DIVERGED_RAD:g} rad.",
        "- **RMS / worst |z| moving**: of max_i |z_i| from the fault onset to the end of the "
        "motion. **Re-entry**: time from the onset to the recovery. **Jitter at rest**: the "
        "largest true joint speed once the reference has stopped, over the healthy runs.",
        "- **Aborted**, **reflexes**, **diverged** count the recoverable faulted runs; "
        "**healthy aborted** and **infeasible aborted** the others. A healthy run that "
        "aborted counts as an infinite jitter at rest.",
        "- **Filter active**: median fraction of periods in which the low-pass moved a "
        "command by more than 1 % of the joint's effort limit; **rate-limited**: median "
        "fraction of periods in which libfranka's rate limiter bound (only on the "
        "rate-limited plant; elsewhere the first such period is the reflex); both over "
        "every run, up to its end or its abort.",
        "- **Fragile**: recoverable faults whose verdict flips when run again with another "
        "noise seed; counted as in the first run.",
        "- Counts are over the physically recoverable faulted test runs; brackets are 95 % "
        "bootstrap intervals (2000 resamples, seeded); the paired tests compare two "
        "controllers on the same runs.",
        "",
        "## Verdict",
        "",
    ]
    for where in where_all:
        robot, plant, tuning = where
        group = [s for s in summary if (s["robot"], s["plant"], s["tuning"]) == where]
        bf = best_of([s for s in group if s["controller"] in ftc])
        bb = best_of([s for s in group if s["controller"] not in ftc])
        if bf is None or bb is None:
            continue
        test = _pair(pairs, bf["controller"], bb["controller"], where)
        target = robot == "panda" and plant == "faithful" and tuning == "tuned"
        v = _verdict(bf, bb, test, target)
        lines.append(f"- **{robot}, {plant} plant, {tuning}**: " + v[0])
        lines += [f"  - {x}" for x in v[1:]]
    lines += [
        "",
        "## How the comparison is made",
        "",
        "- Scenarios: `ftc_pin.studies.benchmark.cases` (paths, plants, payloads, the "
        "disjoint training and test sets); faults are loss-of-effectiveness steps on every "
        "joint. The plants, and the sources of their figures, are in its docstring.",
        "- Every controller starts from its `for_robot` design and is tuned by the same "
        "procedure: "
        + presets_doc["provenance"]["optimiser"]
        + "; budget: "
        + presets_doc["provenance"]["budget"]
        + "; objective: "
        + presets_doc["provenance"]["objective"]
        + ".",
        "- A fault counts only if it is physically recoverable: inverse dynamics of the "
        "reference on the true arm, its friction and the disturbance included, must fit "
        "within 0.8 e tau_max on the faulted joint (`ftc_pin.analysis.feasibility`). "
        "Infeasible ones are listed below each table.",
        "",
    ]
    for where in where_all:
        robot, plant, tuning = where
        group = [s for s in summary if (s["robot"], s["plant"], s["tuning"]) == where]
        group.sort(key=lambda s: s["controller"])
        lines += [f"## {robot}, {plant} plant, {tuning}", ""] + _table(group) + [""]
        n_inf = group[0]["infeasible runs"] if group else 0
        why = group[0]["infeasible"] if group else []
        if why:
            lines += [f"Infeasible ({n_inf} faults, not counted): " + "; ".join(why) + ".", ""]
        mine = [p for p in pairs if (p["robot"], p["plant"], p["tuning"]) == where]
        if mine:
            lines += [
                "Paired tests (same runs): a, b, runs, only a recovers, only b recovers, "
                "McNemar p, median RMS difference a - b [rad], Wilcoxon p; **bold**: "
                f"p < {ALPHA:g}.",
                "",
                "| a | b | runs | only a | only b | McNemar p | median diff [rad] | Wilcoxon p |",
                "|---|---|---|---|---|---|---|---|",
            ]
            for p in mine:
                t: Paired = p["test"]

                def bold(x: float) -> str:
                    return f"**{x:.3g}**" if x < ALPHA else f"{x:.3g}"

                lines.append(
                    f"| {p['a']} | {p['b']} | {t.n} | {t.only_a} | {t.only_b} | "
                    f"{bold(t.p_mcnemar)} | {t.median_diff:+.3g} | {bold(t.p_wilcoxon)} |"
                )
            lines.append("")
        fr = [(s["controller"], c) for s in group for c in s["fragile cases"]]
        if fr:
            lines += ["Fragile faults: " + "; ".join(f"{c}: {x}" for c, x in fr), ""]
    lines += ["## Tuning", ""]
    if figure:
        lines += [f"![tuning curves]({figure})", ""]
    lines += tuning_table(presets_doc) + [""]
    lines += ["## Tuned parameters", "", "```json", json.dumps(presets_doc, indent=1), "```", ""]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))
    return path
