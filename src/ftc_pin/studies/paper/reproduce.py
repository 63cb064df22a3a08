"""``ftc-pin reproduce``: the paper's four cases on the bundled URDF, for the
printed gains and for the documented gains, with Table 1 and the figures.

Everything in ``docs/reproduction.md`` is written by :func:`reproduce`; the
command is ``ftc-pin reproduce --check-dt --doc docs/reproduction.md --out docs/reproduction``.
"""

from __future__ import annotations

import json
import math
import platform
import time
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ...analysis.metrics import (
    DEFAULT_POSITION_BAND,
    DEFAULT_SPEED_BAND,
)
from ...backends.simulated import positive_number
from ...control.gains import DSMCGains
from ...exceptions import DivergenceError
from ...plant.engine import check_substeps
from ...sim.result import SimulationResult
from ..runner import run_all
from .cases import (
    PAPER_CASES,
    PAPER_DURATION,
    PAPER_FAULT_TIME,
    TABLE1_CLAIMS,
    claim_met,
    paper_scenario,
)

__all__ = ["CaseOutcome", "Reproduction", "ReproductionSettings", "reproduce", "run_paper_case"]

QUANTITIES = ("position", "speed", "torque")


@dataclass(frozen=True)
class ReproductionSettings:
    """How the reproduction is run and judged.

    Attributes:
        dt: control period [s] (the torque is held over it); the plant steps
            with RK4 at the same period unless ``substeps`` > 1.
        duration: simulated time [s].
        position_band: |z| band of the fault-tolerance time [rad].
        speed_band: |z'| band of the fault-tolerance time [rad/s].
        torque_band: torque band as a fraction of the steady profile's peak.
        smoothing: moving-average width for the torque criterion [s].
        substeps: plant steps per control period, at most
            :data:`~ftc_pin.plant.engine.MAX_SUBSTEPS`, and the run within
            :data:`~ftc_pin.plant.engine.MAX_PLANT_STEPS` (checked at construction).
    """

    dt: float = 1e-4
    duration: float = PAPER_DURATION
    position_band: float = DEFAULT_POSITION_BAND
    speed_band: float = DEFAULT_SPEED_BAND
    torque_band: float = 0.1
    smoothing: float = 0.1
    substeps: int = 1

    def __post_init__(self) -> None:
        # checked before the first case runs: a bad substeps would otherwise hang a worker
        dt = positive_number("dt", self.dt, "a control period > 0 s")
        duration = positive_number("duration", self.duration, "a duration > 0 s")
        check_substeps(self.substeps, max(1, round(duration / dt)))


def gain_sets() -> dict[str, DSMCGains]:
    """The two gain sets compared: as printed, and the documented set."""
    return {"printed": DSMCGains.paper(), "documented": DSMCGains.two_link_tuned()}


def run_paper_case(
    case: int,
    gains: DSMCGains,
    settings: ReproductionSettings = ReproductionSettings(),
    *,
    progress: bool | None = False,
    duration: float | None = None,
) -> SimulationResult:
    """Simulate one of the paper's cases on the bundled arm (gravity 9.8, q0 = v0 = 0)."""
    scenario = paper_scenario(
        case,
        gains,
        settings.dt,
        duration=settings.duration if duration is None else duration,
        substeps=settings.substeps,
    )
    return scenario.run(progress=progress)


@dataclass(frozen=True)
class CaseOutcome:
    """What one run gave, per link: times [s] for position, speed and torque.

    For case 1 (no fault) the times are measured from t = 0 (convergence from
    the initial state); for cases 2-4 from the fault onset. ``inf`` means the
    band was not entered for good before the end of the run.
    """

    case: int
    gains: str
    dt: float
    diverged: str | None
    times: dict[int, tuple[float, float, float]] = field(default_factory=dict)
    rms_before: tuple[float, ...] = ()
    rms_after: tuple[float, ...] = ()
    max_after: tuple[float, ...] = ()
    peak_torque: tuple[float, ...] = ()
    chattering: tuple[float, ...] = ()
    K_hat_end: float = math.nan
    xi_hat_end: float = math.nan
    backend: str = ""


def evaluate(
    result: SimulationResult, case: int, gains: str, s: ReproductionSettings
) -> CaseOutcome:
    """Table 1 times and quality figures of one run."""
    start = 0.0 if case == 1 else PAPER_FAULT_TIME
    times = {}
    for j in range(result.robot.nv):
        pos = result.settling_time(
            j, start=start, position_band=s.position_band, speed_band=math.inf
        )
        spd = result.settling_time(j, start=start, position_band=math.inf, speed_band=s.speed_band)
        tq = result.torque_reconvergence_time(
            j, band_fraction=s.torque_band, smoothing=s.smoothing, start=start
        )
        times[j] = (pos, spd, tq)
    end = result.t[-1]
    st = result.controller_states
    return CaseOutcome(
        case=case,
        gains=gains,
        dt=result.dt,
        diverged=None,
        times=times,
        rms_before=tuple(result.rms_error(PAPER_FAULT_TIME - 5.0, PAPER_FAULT_TIME)),
        rms_after=tuple(result.rms_error(end - 5.0, end)),
        max_after=tuple(result.max_error(end - 5.0, end)),
        peak_torque=tuple(np.abs(result.tau_cmd).max(axis=0)),
        chattering=tuple(result.chattering_index(end - 5.0, end)),
        K_hat_end=float(st["K_hat"][-1]),
        xi_hat_end=float(st["xi_hat"][-1]),
        backend=str(result.backend.get("controller", "")),
    )


def _job(args: tuple[int, str, DSMCGains, ReproductionSettings, str | None]):
    """One run, judged; with a folder, its two figures too (drawn in the worker, in parallel)."""
    case, label, gains, settings, fig_dir = args
    scenario = paper_scenario(
        case, gains, settings.dt, duration=settings.duration, substeps=settings.substeps
    )
    try:
        res = scenario.run(progress=False)
    except DivergenceError as exc:
        backend = scenario.controller.backend
        out = CaseOutcome(case, label, settings.dt, str(exc), backend=backend)
        return case, label, settings.dt, None, out, []
    outcome = evaluate(res, case, label, settings)
    files = case_figures(res, case, label, Path(fig_dir)) if fig_dir is not None else []
    return case, label, settings.dt, res, outcome, files


def _cpus() -> int:
    import os

    return os.cpu_count() or 1


@dataclass
class Reproduction:
    """The outcome of :func:`reproduce`: per-run outcomes, results and written files."""

    settings: ReproductionSettings
    outcomes: dict[tuple[str, int], CaseOutcome]
    results: dict[tuple[str, int], SimulationResult]
    dt_check: dict[int, CaseOutcome]
    files: list[Path]
    wall_time: float
    backend: str = ""

    # ------------------------------------------------------------ tables
    def table1_rows(self) -> list[dict[str, object]]:
        rows = []
        for case in PAPER_CASES:
            for j in (0, 1):
                for qi, qty in enumerate(QUANTITIES):
                    claim = TABLE1_CLAIMS[case][j][qi]
                    row: dict[str, object] = {
                        "case": case,
                        "link": j + 1,
                        "quantity": qty,
                        "paper": claim,
                    }
                    for label in ("printed", "documented"):
                        o = self.outcomes[(label, case)]
                        if o.diverged:
                            row[label] = None
                            row[f"{label}_meets"] = False if claim is not None else None
                        else:
                            val = o.times[j][qi]
                            row[label] = val
                            row[f"{label}_meets"] = claim_met(claim, val)
                    rows.append(row)
        return rows

    def all_claims_met(self, label: str) -> bool:
        return all(r[f"{label}_meets"] is not False for r in self.table1_rows())

    def to_json(self) -> dict[str, object]:
        def clean(x):
            if isinstance(x, float) and not math.isfinite(x):
                return None if math.isnan(x) else "inf"
            if isinstance(x, dict):
                return {str(k): clean(v) for k, v in x.items()}
            if isinstance(x, (list, tuple)):
                return [clean(v) for v in x]
            return x

        return clean(
            {
                "settings": asdict(self.settings),
                "gains": {k: asdict(g) for k, g in gain_sets().items()},
                "definitions": _DEFINITIONS,
                "table1": self.table1_rows(),
                "runs": [asdict(o) for o in self.outcomes.values()],
                "dt_check": [asdict(o) for o in self.dt_check.values()],
                "wall_time_s": self.wall_time,
                "controller_backend": self.backend,
                "machine": {"python": platform.python_version(), "cpus": _cpus()},
            }
        )

    def table1_markdown(self) -> str:
        head = (
            "| case | link | quantity | paper claim [s] | printed gains [s] | meets | "
            "documented gains [s] | meets |\n|---|---|---|---|---|---|---|---|\n"
        )
        lines = []
        for r in self.table1_rows():
            lines.append(
                f"| {r['case']} | {r['link']} | {r['quantity']} | {_fmt_claim(r['paper'])} | "
                f"{_fmt_time(r['printed'], self.outcomes[('printed', r['case'])])} | "
                f"{_fmt_meets(r['printed_meets'])} | "
                f"{_fmt_time(r['documented'], self.outcomes[('documented', r['case'])])} | "
                f"{_fmt_meets(r['documented_meets'])} |"
            )
        return head + "\n".join(lines) + "\n"

    def quality_markdown(self) -> str:
        head = (
            "| case | gains | RMS z, 5-10 s [rad] | RMS z, last 5 s [rad] | max abs z, last 5 s "
            "[rad] | peak abs tau [N m] | chattering, last 5 s [N m/s] | K_hat(end) | "
            "xi_hat(end) |\n|---|---|---|---|---|---|---|---|---|\n"
        )
        lines = []
        for case in PAPER_CASES:
            for label in ("printed", "documented"):
                o = self.outcomes[(label, case)]
                if o.diverged:
                    lines.append(f"| {case} | {label} | {o.diverged} |||||||")
                    continue
                lines.append(
                    f"| {case} | {label} | {_vec(o.rms_before)} | {_vec(o.rms_after)} | "
                    f"{_vec(o.max_after)} | {_vec(o.peak_torque, '.1f')} | "
                    f"{_vec(o.chattering, '.3g')} | {o.K_hat_end:.3f} | {o.xi_hat_end:.3f} |"
                )
        return head + "\n".join(lines) + "\n"

    def dt_check_markdown(self) -> str:
        if not self.dt_check:
            return "(not run; use --check-dt)\n"
        s = self.settings
        head = (
            f"| case | link | quantity | dt = {s.dt:g} s | dt = {s.dt / 2:g} s |\n"
            "|---|---|---|---|---|\n"
        )
        lines = []
        for case, half in self.dt_check.items():
            full = self.outcomes[("documented", case)]
            for j in (0, 1):
                for qi, qty in enumerate(QUANTITIES):
                    a = full.times[j][qi] if not full.diverged else math.nan
                    b = half.times[j][qi] if not half.diverged else math.nan
                    lines.append(f"| {case} | {j + 1} | {qty} | {_fmt_num(a)} | {_fmt_num(b)} |")
        return head + "\n".join(lines) + "\n"


def _vec(x: Iterable[float], fmt: str = ".4f") -> str:
    return ", ".join(format(v, fmt) for v in x)


def _fmt_num(x: float) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "diverged"
    return "never" if math.isinf(x) else f"{x:.2f}"


def _fmt_claim(c: float | None) -> str:
    return "/" if c is None else f"{c:g}"


def _fmt_time(x: float | None, o: CaseOutcome) -> str:
    if o.diverged:
        return "diverged"
    return _fmt_num(x)  # type: ignore[arg-type]


def _fmt_meets(m: bool | None) -> str:
    return "" if m is None else ("yes" if m else "**no**")


_DEFINITIONS = {
    "position": "time from the reference instant (t = 0 in case 1, the fault at 10 s otherwise) "
    "until |z_i| <= position_band holds at every later sample",
    "speed": "the same with |z_i'| <= speed_band",
    "torque": "the same for the 100 ms moving average of tau_i against its steady profile (the "
    "run's last 2 s period repeated), band = torque_band x the profile's peak |tau_i|",
    "never": "the band is not entered for good before the end of the run (20 s)",
}


def reproduce(
    out_dir: str | Path = "reproduction",
    settings: ReproductionSettings = ReproductionSettings(),
    *,
    workers: int | None = None,
    check_dt: bool = False,
    figures: bool = True,
    progress: bool | None = None,
) -> Reproduction:
    """Run the four cases for both gain sets, write Table 1 (Markdown, JSON) and figures.

    Args:
        out_dir: folder for ``table1.md``, ``table1.json`` and the PNG figures.
        settings: time step, bands, ... (:class:`ReproductionSettings`).
        workers: processes (default: all cores).
        check_dt: also run the documented gains at dt / 2 and report both.
        figures: write the figures.
        progress: progress bar over the runs (None: only on a terminal).
    """
    t_start = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    sets = gain_sets()
    fig_dir = str(out) if figures else None
    jobs = [
        (case, label, g, settings, fig_dir) for label, g in sets.items() for case in PAPER_CASES
    ]
    if check_dt:
        half = ReproductionSettings(**{**asdict(settings), "dt": settings.dt / 2})
        jobs += [(case, "documented", sets["documented"], half, None) for case in PAPER_CASES]
    # longest jobs first keeps both cores busy
    jobs.sort(key=lambda j: j[3].dt)
    outcomes: dict[tuple[str, int], CaseOutcome] = {}
    results: dict[tuple[str, int], SimulationResult] = {}
    dt_check: dict[int, CaseOutcome] = {}
    drawn: dict[tuple[str, int], list[Path]] = {}
    for _, (case, label, dt, res, outcome, files) in run_all(
        _job, jobs, workers=workers, desc="paper cases", progress=progress
    ):
        if dt == settings.dt:
            outcomes[(label, case)] = outcome
            drawn[(label, case)] = files
            if res is not None:
                results[(label, case)] = res
        else:
            dt_check[case] = outcome
    dt_check = dict(sorted(dt_check.items()))
    backends = sorted({o.backend for o in (*outcomes.values(), *dt_check.values())})
    rep = Reproduction(settings, outcomes, results, dt_check, [], 0.0, "+".join(backends))
    files = []
    if figures:
        for case in PAPER_CASES:  # the per-case figures, in the paper's order
            files += [f for label in ("documented", "printed") for f in drawn[(label, case)]]
        files += summary_figures(rep, out)
    rep.wall_time = time.perf_counter() - t_start
    (out / "table1.md").write_text(
        f"Law backend: {rep.backend} (the law's one implementation; numba and plain Python "
        "give identical results)\n\n"
        "## Table 1\n\n"
        + rep.table1_markdown()
        + "\n## Tracking quality\n\n"
        + rep.quality_markdown()
        + "\n## Time-step check (documented gains)\n\n"
        + rep.dt_check_markdown()
    )
    (out / "table1.json").write_text(json.dumps(rep.to_json(), indent=1) + "\n")
    files += [out / "table1.md", out / "table1.json"]
    rep.files = files
    return rep


def case_figures(res: SimulationResult, case: int, label: str, out: Path) -> list[Path]:
    """Figures ``case`` (tracking) and ``case + 4`` (torque) of the paper for one gain set."""
    from ...plots import _plt, plot_torques, plot_tracking

    plt = _plt()
    g = "documented gains" if label == "documented" else "printed gains"
    fig = plot_tracking(
        res, labels=[g], title=f"Case {case} ({PAPER_CASES[case].description}): tracking, {g}"
    )
    tracking = out / f"fig{case}_case{case}_tracking_{label}.png"
    fig.savefig(tracking)
    plt.close(fig)
    fig = plot_torques(res, labels=[g], title=f"Case {case}: control torque, {g}")
    torque = out / f"fig{case + 4}_case{case}_torque_{label}.png"
    fig.savefig(torque)
    plt.close(fig)
    return [tracking, torque]


def summary_figures(rep: Reproduction, out: Path) -> list[Path]:
    """Figures 9 (the adaptive estimates) and 10 (the position errors), over every run."""
    from ...plots import _plt, plot_errors, plot_estimates

    plt = _plt()
    files = []
    runs, labels = [], []
    for label in ("documented", "printed"):
        for case in PAPER_CASES:
            if (label, case) in rep.results:
                runs.append(rep.results[(label, case)])
                labels.append(f"case {case}, {label}")
    if runs:
        fig = plot_estimates(runs, labels=labels, title="Adaptive estimates")
        p = out / "fig9_estimates.png"
        fig.savefig(p)
        plt.close(fig)
        files.append(p)
        for label in ("documented", "printed"):
            sel = [(r, lab) for r, lab in zip(runs, labels) if lab.endswith(label)]
            if not sel:
                continue
            fig = plot_errors(
                [r for r, _ in sel],
                labels=[lab for _, lab in sel],
                position_band=rep.settings.position_band,
                title=f"Position error, {label} gains",
            )
            p = out / f"fig10_errors_{label}.png"
            fig.savefig(p)
            plt.close(fig)
            files.append(p)
    return files


def summary_text(rep: Reproduction) -> str:
    """What ``ftc-pin reproduce`` prints."""
    s = rep.settings
    lines = [
        f"Paper reproduction on the bundled two-link URDF: dt = {s.dt:g} s, RK4, "
        f"{s.duration:g} s, bands |z| <= {s.position_band:g} rad, |z'| <= {s.speed_band:g} rad/s, "
        f"torque {s.torque_band:.0%} of peak",
        "",
        rep.table1_markdown(),
        rep.quality_markdown(),
    ]
    if rep.dt_check:
        lines += ["Time-step check (documented gains):", rep.dt_check_markdown()]
    for label in ("printed", "documented"):
        met = rep.all_claims_met(label)
        verdict = "all Table 1 claims met" if met else "Table 1 claims NOT met"
        lines.append(f"{label} gains: {verdict}")
    lines.append(f"law backend: {rep.backend}")
    lines.append(f"wrote {len(rep.files)} files; wall time {rep.wall_time:.1f} s")
    return "\n".join(lines)
