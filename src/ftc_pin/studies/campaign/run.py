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

from ..._atomic import sweep
from ...analysis.feasibility import check_feasible
from ...exceptions import DivergenceError
from ...faults.actuator import ActuatorFault
from ..provenance import digest
from ..rows import METRICS, Judging, failure, judge
from ..runner import Interrupted, run_all
from .spec import Campaign, ScenarioSpec
from .storage import Planned, load_rows, rows_dir, write_plan, write_row, write_series, write_table

__all__ = ["CampaignResult", "run_campaign", "run_scenario", "scenario_digest"]


def scenario_digest(spec: ScenarioSpec) -> str:
    """The SHA-256 of a scenario's full recipe (every field but ``keep_series`` and ``label``)."""
    d = asdict(spec)
    d.pop("keep_series")
    d.pop("label")
    return digest(d)


def _plan(specs: list[ScenarioSpec]) -> dict[str, Planned]:
    return {s.id: Planned(scenario_digest(s), s.params()) for s in specs}


def run_scenario(spec: ScenarioSpec, series_dir: str | None = None) -> dict[str, Any]:
    """Run one scenario and return its row; failures become rows, a signal raises.

    The row is the scenario's parameter columns, the feasibility oracle's
    ``feasible`` and ``why`` (on the true arm, its friction and disturbance
    included), and the metric columns of the one row schema
    (:mod:`ftc_pin.studies.rows`), judged by the campaign's bands while the
    reference moves.
    """
    row = spec.params()
    t0 = time.perf_counter()
    row.update(feasible=True, why="", **METRICS)
    judging = Judging()
    try:
        judging, window = spec.judging()
        parts = spec.parts()
        robot, rig, ref, faults = parts
        # whether the fault is recoverable does not depend on the controller: it is
        # known before the controller is built, so a run whose controller fails keeps it
        feas = check_feasible(
            rig.plant,
            ref,
            [f for f in faults if isinstance(f, ActuatorFault)],
            spec.duration,
            disturbance=rig.disturbance,
        )
        row.update(feasible=feas.recoverable, why=feas.reason)
        res = spec.scenario(parts).run(progress=False)
        fault = None
        if spec.fault_kind is not None:
            fault = (
                robot.joint_index(spec.fault_joint),
                spec.fault_kind,
                math.nan if spec.factor is None else float(spec.factor),
            )
        row.update(judge(res, window, onset=spec.onset, fault=fault, judging=judging))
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
        row.update(failure("diverged", str(exc), judging))
    except Interrupted:  # a signal stops the campaign; the interrupted run has no row
        raise
    except Exception as exc:  # a failed scenario is a row, not a crash
        row.update(failure("failed", f"{type(exc).__name__}: {exc}", judging))
    row["wall_time"] = time.perf_counter() - t0
    return row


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
    for folder in (out, rows_dir(out), out / "series"):  # what killed writers left
        sweep(folder)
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
