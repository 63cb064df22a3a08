"""Writes ``docs/reproduction.md`` from a :class:`~ftc_pin.studies.paper.reproduce.Reproduction`.

Every number on the page comes from the run that writes it.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from .cases import PAPER_CASES, TABLE1_CLAIMS
from .reproduce import Reproduction, gain_sets

__all__ = ["write_reproduction_doc"]

COMMAND = "ftc-pin reproduce --check-dt --out docs/reproduction --doc docs/reproduction.md"


def _failed_claims(rep: Reproduction, label: str) -> list[str]:
    out = []
    for r in rep.table1_rows():
        if r[f"{label}_meets"] is False:
            val = r[label]
            shown = "diverged" if val is None else ("never" if math.isinf(val) else f"{val:.2f} s")
            out.append(
                f"case {r['case']}, link {r['link']}, {r['quantity']}: claim {r['paper']:g} s, "
                f"measured {shown}"
            )
    return out


def _dt_spread(rep: Reproduction) -> float:
    """Largest |time at dt - time at dt/2| over the finite pairs of the time-step check."""
    spread = 0.0
    for case, half in rep.dt_check.items():
        full = rep.outcomes[("documented", case)]
        if full.diverged or half.diverged:
            return math.inf
        for j in full.times:
            for a, b in zip(full.times[j], half.times[j]):
                if math.isfinite(a) and math.isfinite(b):
                    spread = max(spread, abs(a - b))
    return spread


def _half_step_meets(rep: Reproduction) -> bool:
    """Whether the documented gains meet every claim at dt / 2 as well."""
    from .cases import claim_met

    for case, half in rep.dt_check.items():
        if half.diverged:
            return False
        for j, claims in TABLE1_CLAIMS[case].items():
            for claim, val in zip(claims, half.times[j]):
                if claim_met(claim, val) is False:
                    return False
    return bool(rep.dt_check)


def write_reproduction_doc(rep: Reproduction, path: Path, fig_dir: Path) -> Path:
    """Write the Markdown page; figures are linked relative to the page."""
    s = rep.settings
    rel = Path(os.path.relpath(fig_dir, path.parent))
    printed, documented = gain_sets()["printed"], gain_sets()["documented"]
    failed = _failed_claims(rep, "printed")
    failed_doc = _failed_claims(rep, "documented")
    o1 = rep.outcomes[("printed", 1)]
    o2p = rep.outcomes[("printed", 2)]
    lines = [
        "# Reproduction of the paper's simulation study",
        "",
        "<!-- generated: edit src/ftc_pin/studies/paper/report.py, not this file -->",
        "",
        f"Regenerate this page, its table and its figures with `{COMMAND}` "
        f"(wall time of the run that wrote it: {rep.wall_time:.0f} s).",
        "",
        "## Set-up",
        "",
        "- Plant: the bundled `urdf/two_link.urdf`, whose Pinocchio dynamics equal the "
        "paper's (45) (see `two_link_arm.md`), gravity 9.8 m/s^2, no friction (F = 0), "
        "q(0) = q'(0) = 0.",
        "- Reference q_d1 = 0.7 sin(pi t), q_d2 = sin(pi t) [rad]; disturbance "
        "tau_d = 0.2 sin(q') [N m]; loss-of-effectiveness steps at 10 s: "
        + "; ".join(f"case {c.number}: {c.description}" for c in PAPER_CASES.values())
        + ".",
        f"- Discrete time, as on a robot: the controller runs every dt = {s.dt:g} s, its "
        "torque is held over the period, its states (chi, K_hat, xi_hat) advance by explicit "
        "Euler; the plant integrates ABA with RK4 at the same step. "
        f"{s.duration:g} s per run.",
        "- The law is Theorem 4 with the dead zones (39)-(40), with the paper's typos fixed: "
        "f = -q_d'' + l (q' - q_d') + chi' (printed with -q_d'); |S|^0.5 sgn(S) element-wise; "
        "the dead-zone condition read as max_i |J_i| >= lambda; chi(0) = 0, K_hat(0) = 0, "
        "xi_hat(0) = 1 (not printed).",
        "",
        "## Definitions used for Table 1",
        "",
        'The paper does not define its "time of fault tolerance". Here, for each link:',
        "",
        f"- **position**: time from the fault (10 s) until |z_i| <= {s.position_band:g} rad "
        "holds at every later sample;",
        f"- **speed**: the same with |z_i'| <= {s.speed_band:g} rad/s;",
        f"- **torque**: the same for the {s.smoothing * 1e3:g} ms moving average of tau_i "
        "against its steady profile (the run's last 2 s period of the reference, repeated), "
        f"with a band of {s.torque_band:.0%} of that profile's peak;",
        "- case 1 has no fault: its times are measured from t = 0 and compared with the "
        "paper's text (tracking within 5 s, torque converged within 4 s);",
        "- **never**: the band is not entered for good before the end of the run; "
        "**0.00**: the fault never pushed the link out of the band.",
        "",
        "The position and speed bands were fixed before the documented gains were chosen. "
        "The torque criterion was first run with a 50 ms window over all samples; two "
        "defects showed on the documented gains' case 1: the last samples' truncated "
        "window biased the steady profile, and the slow wander of a 50 ms mean of the "
        "chattering torque (1.75 N m on link 2, against a 1.7 N m band) flagged an "
        "already settled link. The window became 100 ms and the truncated samples are "
        "left out. Every definition is applied unchanged to both gain sets "
        "(`ftc_pin.analysis.metrics`).",
        "",
        "## Table 1: paper claim, printed gains, documented gains",
        "",
        rep.table1_markdown(),
        "## The printed gains",
        "",
        f"`DSMCGains.paper()`: {printed!r}.",
        "",
    ]
    if failed:
        lines += [
            f"They fail {len(failed)} of the paper's claims:",
            "",
            *[f"- {f}" for f in failed],
            "",
        ]
    else:  # pragma: no cover - would be news
        lines += ["They meet every claim.", ""]
    if not o1.diverged:
        lines += [
            "Why: with l = 0.001 1/s the sliding surface S = z' + l z, once reached, lets the "
            "position error decay as exp(-0.001 t), a time constant of 1000 s: S = 0 "
            "does not pull z back to 0 within a 20 s run. And the finite-time phase "
            "S' = -rho1 |S|^0.5 sgn S takes 2 |S(0)|^0.5 / rho1 to finish: with "
            "|S(0)| = |q_d'(0)| = pi rad/s on link 2 and rho1 = 0.3 that is "
            f"{2 * math.sqrt(math.pi) / 0.3:.1f} s. Measured without any fault (case 1), "
            f"the RMS position error over the last 5 s is {o1.rms_after[0]:.3f} rad (link 1) "
            f"and {o1.rms_after[1]:.3f} rad (link 2); the positions drift far from the "
            "reference while the speeds roughly follow it.",
            "",
        ]
    if not o2p.diverged:
        lines += [
            f"In case 2 (e2 = 0.2) the RMS position error of link 2 over the last 5 s is "
            f"{o2p.rms_after[1]:.3f} rad.",
            "",
        ]
    lines += [
        "## The documented gains",
        "",
        f"`DSMCGains.two_link_tuned()`: {documented!r}.",
        "",
        "Only l, rho1 and rho2 differ from the printed set: l = 3 1/s gives the "
        "position error a 0.33 s time constant on S = 0, rho1 = 3 a reaching time of "
        f"{2 * math.sqrt(math.pi) / 3:.2f} s, and rho2 = 6 > rho1 keeps J ahead of S "
        "(Remark 6). The law, its definitions and the bands are unchanged. "
        + (
            "With them every claim of Table 1 is met."
            if not failed_doc
            else "Claims still failed: " + "; ".join(failed_doc) + "."
        )
        + " How robust this is to each gain and to the time step: `gains.md`.",
        "",
        "## Tracking quality",
        "",
        "Position errors per link (link 1, link 2), the largest commanded torque, the "
        "chattering index (total variation of the torque per second) and the final "
        "adaptive estimates.",
        "",
        rep.quality_markdown(),
        "The switching term (gamma + K_hat) sgn(J) flips sign from one control period "
        "to the next once J is near 0: the paper's law chatters at the control rate, "
        "with the amplitude that the chattering index shows. A boundary layer "
        "(`AdaptiveDSMC(..., boundary_layer=phi)`) is available but off here, to stay "
        "with the paper.",
        "",
        "## Time-step check",
        "",
        f"The documented gains at dt = {s.dt:g} s and at half that step (same definitions):",
        "",
        rep.dt_check_markdown(),
        f"Halving the step moves individual times by up to {_dt_spread(rep):.2f} s; "
        + (
            "every claim holds at both steps. "
            if _half_step_meets(rep)
            else "**some claims fail at the half step.** "
        )
        + "Part of that spread is not the step at all. With pure "
        "sgn(J) switching a difference of one rounding error in J flips a sign, and runs "
        "that agree to 1e-9 rad for the first seconds then separate by millimetres "
        "(`performance.md`, trajectory agreement). The law has one implementation "
        "(`ftc_pin.control.law`), compiled by numba when it is installed and run as plain "
        "Python otherwise; the two give identical torques bit for bit (a test checks it), so "
        "these numbers do not depend on whether numba is installed. Backend that ran for "
        f"this page: {rep.backend}.",
        "",
        "## Figures",
        "",
        "The paper's Figures 1-4 (position and speed tracking) and 5-8 (control torque), "
        "for the documented gains and for the printed gains; the fault onset is the "
        "dotted red line.",
        "",
    ]
    for case in PAPER_CASES:
        for label in ("documented", "printed"):
            lines.append(
                f"![case {case} tracking, {label}]({rel}/fig{case}_case{case}_tracking_{label}.png)"
            )
            lines.append("")
        for label in ("documented", "printed"):
            lines.append(
                f"![case {case} torque, {label}]({rel}/fig{case + 4}_case{case}_torque_{label}.png)"
            )
            lines.append("")
    lines += [
        f"![adaptive estimates]({rel}/fig9_estimates.png)",
        "",
        f"![errors, documented gains]({rel}/fig10_errors_documented.png)",
        "",
        f"![errors, printed gains]({rel}/fig10_errors_printed.png)",
        "",
        f"The same table as data: [`{rel}/table1.json`]({rel}/table1.json).",
        "",
    ]
    assert set(TABLE1_CLAIMS) == set(PAPER_CASES)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))
    return path
