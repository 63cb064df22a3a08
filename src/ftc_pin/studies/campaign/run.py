"""Running a campaign: one row per scenario, on the shared runner, resumable.

:func:`run_scenario` turns a :class:`~ftc_pin.studies.campaign.spec.ScenarioSpec`
into its :class:`~ftc_pin.Scenario`, runs it and returns its row; a run that
diverges or fails becomes a row marked as such. :func:`run_campaign` validates
the whole plan first, writes it to ``campaign.json`` (every scenario's id, the
digest of its recipe and its parameter columns, sealed), runs the scenarios
that have no current row yet (and, by default, retries the failed ones) on
:func:`ftc_pin.studies.runner.run_all`, and writes each row as soon as it
arrives, so an interrupted campaign resumes. A row is current when the code in
use computed it for the same recipe (:mod:`ftc_pin.studies.provenance`); an
edited, foreign or stale row is set apart and recomputed.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...exceptions import DivergenceError
from ..provenance import digest
from ..runner import Interrupted, run_all
from .spec import Campaign, ScenarioSpec
from .storage import Planned, load_rows, rows_dir, write_plan, write_row, write_series, write_table

__all__ = ["CampaignResult", "run_campaign", "run_scenario", "scenario_digest"]


def scenario_digest(spec: ScenarioSpec) -> str:
    """The SHA-256 of a scenario's full recipe (every field but ``keep_series``)."""
    d = asdict(spec)
    d.pop("keep_series")
    return digest(d)


def _plan(specs: list[ScenarioSpec]) -> dict[str, Planned]:
    return {s.id: Planned(scenario_digest(s), s.params()) for s in specs}


def run_scenario(spec: ScenarioSpec, series_dir: str | None = None) -> dict[str, Any]:
    """Run one scenario and return its row; failures become rows, a signal raises."""
    row = spec.params()
    t0 = time.perf_counter()
    metrics: dict[str, Any] = {
        "status": "ok",
        "error": "",
        "recovered": False,
        "fault_tolerance_time": math.nan,
        "rms_before": math.nan,
        "max_before": math.nan,
        "rms_after": math.nan,
        "max_after": math.nan,
        "peak_torque": math.nan,
        "saturation_time": math.nan,
        "chattering": math.nan,
        "energy": math.nan,
    }
    try:
        scenario = spec.scenario()
        res = scenario.run(progress=False)
        robot = scenario.robot
        onset = spec.onset if spec.onset is not None else 0.0
        end = float(res.t[-1])
        worst = max(
            res.settling_time(
                j,
                start=onset,
                position_band=spec.position_band,
                speed_band=spec.speed_band,
                min_hold=spec.min_hold,
            )
            for j in range(robot.nv)
        )
        before = (max(0.0, onset - 5.0), onset) if onset > 0 else (0.0, 0.0)
        lim = robot.effort_limit
        saturated = np.any(np.abs(res.tau_cmd) >= lim * (1 - 1e-9), axis=1)
        metrics.update(
            recovered=bool(math.isfinite(worst)),
            fault_tolerance_time=float(worst),
            rms_before=float(res.rms_error(*before).max()),
            max_before=float(res.max_error(*before).max()),
            rms_after=float(res.rms_error(onset, end).max()),
            max_after=float(res.max_error(onset, end).max()),
            peak_torque=float(np.abs(res.tau_cmd).max()),
            saturation_time=float(saturated.sum() * spec.dt),
            chattering=float(res.chattering_index(onset, end).max()),
            energy=float(res.control_energy().sum()),
        )
        metrics.update(_estimate_columns(spec, res, robot))
        if spec.keep_series and series_dir is not None:
            write_series(
                Path(series_dir) / f"{spec.id}.npz",
                t=res.t,
                q=res.q,
                v=res.v,
                q_ref=res.q_ref,
                tau_cmd=res.tau_cmd,
                tau_applied=res.tau_applied,
            )
    except DivergenceError as exc:
        metrics.update(status="diverged", error=str(exc))
    except Interrupted:  # a signal stops the campaign; the interrupted run has no row
        raise
    except Exception as exc:  # a failed scenario is a row, not a crash
        metrics.update(status="failed", error=f"{type(exc).__name__}: {exc}")
    row.update(metrics)
    row["wall_time"] = time.perf_counter() - t0
    return row


def _estimate_columns(spec: ScenarioSpec, res, robot) -> dict[str, float]:
    """The adaptive fault estimate at the end beside the truth it estimates, 1 / e.

    For the per-joint law, xi_hat of the faulted joint (it estimates 1 / e_i); for
    the paper's scalar law, its single xi_hat (an estimate of 1 / (1 - ||I - E||)).
    NaN where the controller has no xi_hat or the fault is not a loss of effectiveness.
    """
    xi = res.controller_states.get("xi_hat")
    out = {"xi_hat_end": math.nan, "xi_true": math.nan, "xi_error": math.nan}
    if xi is None:
        return out
    last = np.asarray(xi[-1])
    if last.ndim == 0:
        out["xi_hat_end"] = float(last)
    elif spec.fault_joint is not None:
        out["xi_hat_end"] = float(last[robot.joint_index(spec.fault_joint)])
    else:
        out["xi_hat_end"] = float(last.max())
    if spec.fault_kind == "loss_of_effectiveness" and spec.factor:
        out["xi_true"] = 1.0 / float(spec.factor)
    elif spec.fault_kind is None:
        out["xi_true"] = 1.0
    out["xi_error"] = out["xi_hat_end"] - out["xi_true"]
    return out


def _run_one(args: tuple[ScenarioSpec, str | None]) -> dict[str, Any]:
    return run_scenario(*args)


@dataclass
class CampaignResult:
    """What :func:`run_campaign` did: the table and where it is."""

    table: Any  # pandas.DataFrame
    out_dir: Path
    computed: list[str]
    reused: list[str]
    wall_time: float

    @property
    def failed(self) -> int:
        """Rows that failed for a reason other than divergence."""
        return int((self.table["status"] == "failed").sum()) if len(self.table) else 0

    def summary(self):
        """Per robot and controller: recovery rate and medians (see ``report.summarize``)."""
        from .report import summarize

        return summarize(self.table)


def run_campaign(
    campaign: Campaign,
    out_dir: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    scheduler_timeout: float = 10.0,
    keep_series: bool = False,
    retry_failed: bool = True,
    progress: bool | None = None,
) -> CampaignResult:
    """Run every scenario without a valid row in ``out_dir`` and write the table.

    Args:
        campaign: the description; validated as a whole before the first run.
        out_dir: ``rows/`` (one JSON file per scenario, written atomically),
            ``results.csv``, ``results.parquet`` and, on request, ``series/``.
        workers: local processes (default: all cores); ignored with ``scheduler``.
        scheduler: a Dask scheduler address (``tcp://host:8786``).
        scheduler_timeout: seconds to wait for the scheduler [s].
        keep_series: also keep each run's time series (``series/<id>.npz``).
        retry_failed: recompute rows whose status is ``failed`` (not ``diverged``).
        progress: ``None``: a bar on a terminal, log lines otherwise.

    Raises:
        CampaignError: the plan is invalid (nothing is run) or has duplicate scenarios.
        Interrupted: SIGINT or SIGTERM; every row finished before it is kept.
    """
    t0 = time.perf_counter()
    campaign.check()
    out = Path(out_dir)
    specs = campaign.scenarios(keep_series=keep_series)  # check() refused duplicates
    rows_dir(out).mkdir(parents=True, exist_ok=True)
    plan = _plan(specs)
    write_plan(out, asdict(campaign), plan)
    said: set[str] = set()  # each warning about the folder's rows once per run
    done = {r["scenario"]: r for r in load_rows(out, plan, said=said)}
    if retry_failed:
        done = {k: r for k, r in done.items() if r["status"] != "failed"}
    todo = [s for s in specs if s.id not in done]
    reused = [s.id for s in specs if s.id in done]
    series = str(out / "series") if keep_series else None
    computed: list[str] = []
    try:
        for _, row in run_all(
            _run_one,
            [(s, series) for s in todo],
            workers=workers,
            scheduler=scheduler,
            scheduler_timeout=scheduler_timeout,
            desc=f"campaign {campaign.name}",
            progress=progress,
            cost=[s.cost() for s in todo],
        ):
            write_row(out, row, plan[row["scenario"]].digest)
            computed.append(str(row["scenario"]))
    finally:
        df = write_table(out, load_rows(out, plan, said=said))
    return CampaignResult(df, out, computed, reused, time.perf_counter() - t0)
