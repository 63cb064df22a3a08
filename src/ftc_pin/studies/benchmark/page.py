"""The benchmark page: definitions and verdict first, then the tables, paired tests and tuning.

Written from :func:`~ftc_pin.studies.benchmark.report.summarize` and
:func:`~ftc_pin.studies.benchmark.report.pairwise`: every figure on the page
comes from the sealed held-out rows.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from ...analysis.stats import Paired
from . import cases as _cases
from .curves import box_table, tuning_table
from .evaluate import BANDS, DIVERGED_RAD
from .families import COMMAND_RATE, DESIGN, FAMILIES, HEDGE
from .report import ALPHA, pairwise

__all__ = ["best_of", "write_report"]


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
    "own rate bound",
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


def _where(s: Mapping[str, Any]) -> tuple:
    return (s["robot"], s["plant"], s["tuning"])


def _group_pairs(pairs: Sequence[Mapping[str, Any]], where: tuple) -> list:
    return [p for p in pairs if _where(p) == where]


def _train_joints(robot: str, plant: str) -> list[int]:
    """The joints the training set faults on ``robot`` (the recoverable ones)."""
    return sorted({c.joint for c in _cases.cases(robot, plant, "train") if c.joint is not None})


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
    n_pairs = max((len(_group_pairs(pairs, w)) for w in {_where(s) for s in summary}), default=0)
    trained = "; ".join(
        f"{r}: " + ", ".join(str(j + 1) for j in _train_joints(r, p))
        for r, p in sorted({(s["robot"], s["plant"]) for s in summary if s["tuning"] == "tuned"})
    )
    where_all = sorted({(s["robot"], s["plant"], s["tuning"]) for s in summary})
    lines = [
        "# Benchmark: tuned controllers judged while the arm moves, by the robot's rules",
        "",
        "<!-- generated: edit src/ftc_pin/studies/benchmark/page.py, not this file -->",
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
        "every run, up to its end or its abort. **Own rate bound**: in how many runs the "
        f"controller's own bound ({COMMAND_RATE:g} N m/s, below) changed a command, and "
        "the largest fraction of periods in which it did.",
        "- **Fragile**: recoverable faults whose verdict flips when run again with another "
        "noise seed; counted as in the first run.",
        "- Counts are over the physically recoverable faulted test runs; brackets are 95 % "
        "bootstrap intervals (2000 resamples, seeded); the paired tests compare two "
        "controllers on the same runs. Their p-values are not corrected for the number of "
        f"pairs compared: with Bonferroni over the {n_pairs} pairs of a group, p < "
        f"{ALPHA / max(n_pairs, 1):.2g} is the threshold.",
        "- **Tuned**: each controller with the preset tuned on that plant; **tuned on P**: "
        "the presets tuned on plant P, unchanged, on another plant (do they transfer?); "
        "**untuned**: the `for_robot` design.",
        "- The **best** controller of a group recovers the most faults; ties go to the "
        "lower median RMS error while moving.",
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
        "joint. The plants, and the sources of their figures, are in its docstring. "
        "Every run is a campaign scenario (`Case.spec`: a `multisine` reference, the "
        "plant table, the fault; `Family.spec`: the controller), run by the campaign's "
        "`run_scenario` and judged by the one row schema: the benchmark is a campaign plus "
        "the tuner (`docs/campaigns.md`).",
        f"- Paths: a seeded multi-sine about the home pose until {_cases.MOVE_UNTIL:g} s, "
        f"a minimum-jerk fade to rest over {_cases.FADE:g} s, then {_cases.REST:g} s at rest. "
        f"Training: on each of {len(_cases.TRAIN_RIGS)} rigs, one healthy run and one fault "
        f"on each of joints {trained}: "
        + "; ".join(
            f"path {path}, {_cases.PAYLOADS['train'][m][0]:g} kg, e = {f:g} at {t:g} s"
            for path, m, _, _, f, t in _cases.TRAIN_RIGS
        )
        + " (each rig with its own plant spread and noise seed; the ideal plant has no "
        "payload). Test: every joint x the factors "
        + ", ".join(f"{f:g}" for f in _cases.TEST_FACTORS)
        + " x paths "
        + ", ".join(map(str, _cases.TEST_PATHS))
        + f", onsets {', '.join(f'{t:g}' for t in _cases.TEST_ONSETS)} s, three payloads "
        "and five noise seeds, none of them in the training set.",
        "- Every controller's `for_robot` design has the same options: "
        + ", ".join(f"`{k}={v!r}`" for k, v in DESIGN.items())
        + " (the same bandwidth on every joint: with per-joint bandwidths a loss on one of "
        "two coupled joints, the Panda's joints 1 and 3, makes the computed-torque error "
        "dynamics unstable; `ftc_pin.control.workspace`). Every family bounds its own "
        f"command's rate to {COMMAND_RATE:g} N m/s (`ftc_pin.control.rate.RateLimited`; "
        "the active `+ observer` families through `ObserverCompensated(command_rate=)`, "
        "so that the observer sees the bound command), as a controller sent through "
        "pylibfranka must: its `writeOnce` applies no rate limiter, and the robot stops "
        "at 1000 N m/s. Every family hedges that bound (pseudo-control hedging, "
        f"`ftc_pin.control.hedge`, return bandwidth {HEDGE:g} rad/s): the law's reference "
        "gives way by the motion the withheld torque would have made, so that a bound "
        "command does not make the law overshoot and ring. The bound and the hedge are the "
        "same for every family, fixed, not tuned; the rate-limited plant adds libfranka's "
        "own limiter behind them.",
        "- The design choices were made after earlier benchmarks' held-out results (one "
        "bandwidth, the 1 s fade and the training joints after the first; the command's "
        "rate bound after the second, whose best controller lost 5 runs to torque-rate "
        "reflexes; the second training rig after the fourth; the hedge after the one at "
        "source 1fdecff026c9, 15 of whose 19 recoverable aborts were on joints 2 and 4 at "
        "e = 0.5 to 0.6, the one traced a slew-rate-induced oscillation of the bound "
        "command). So this one is judged on "
        "test scenarios drawn afresh: paths, onsets, "
        "noise seeds and plant spreads that neither an earlier test set nor the training "
        "set has.",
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
    lines += box_table(presets_doc) + [""]
    lines += ["## Tuned parameters", "", "```json", json.dumps(presets_doc, indent=1), "```", ""]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))
    return path
