"""One benchmark run and its row: the fault-tolerance metrics, on the true state.

Row columns (every one computed on the true plant state, never the measured one):

- ``recovered``: every joint back in |z| <= 0.02 rad and |z'| <= 0.5 rad/s for
  good, for at least the last 1 s (healthy runs: from 1 s after the start). The
  speed band is wider than the paper's 0.1 rad/s on purpose: on the realistic
  plant, 1e-4 rad of encoder noise differentiated at 1 kHz gives about
  0.08 rad/s (1 sigma) of measured-velocity noise, and a 0.1 rad/s band on the
  true speed would judge the sensor rather than the controller; 0.5 rad/s still
  catches an oscillating or drifting joint;
- ``recover_time`` [s] after the onset (inf if not recovered);
- ``worst_after`` [rad]: the largest |z| over all joints after the onset;
- ``iae_after`` [rad s]: the integral of max_i |z_i| after the onset;
- ``peak_effort``: the largest |tau_applied_i| / tau_max,i;
- ``max_rate`` [N m/s]: the largest |tau_cmd| change per second;
- ``chattering`` [N m/s]: total variation of tau_cmd per second, summed over joints;
- ``energy`` [N^2 m^2 s]; ``feasible`` and ``why`` from the feasibility oracle;
- ``status``: ``ok``, ``diverged`` (a row, with the error) or ``failed``.

The tuning cost of a row is ``worst_after`` (capped at 1 rad) + 1 if not
recovered + 10 if diverged: lower is better.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from ...analysis.feasibility import check_feasible
from ...exceptions import DivergenceError
from ...sim.loop import simulate
from ..runner import Interrupted
from .cases import DT, DURATION, Case, model_of, plant_of, preset_of, reference_of
from .families import family

__all__ = ["cost", "run_case"]

BANDS = (0.02, 0.5)
MIN_HOLD = 1.0


def cost(row: Mapping[str, Any]) -> float:
    """The tuning objective of one row (module docstring)."""
    if row["status"] != "ok":
        return 12.0
    return min(float(row["worst_after"]), 1.0) + (0.0 if row["recovered"] else 1.0)


def run_case(args: tuple[str, Mapping[str, float], Case]) -> dict[str, Any]:
    """Simulate ``family(name).make(...)`` with ``params`` on ``case``; return its row."""
    name, params, case = args
    t0 = time.perf_counter()
    model = model_of(case.robot)
    plant = plant_of(case.robot, case.plant)
    ref = reference_of(case.robot)
    faults = case.faults()
    feas = check_feasible(plant, ref, faults, DURATION)
    row: dict[str, Any] = {
        "robot": case.robot,
        "plant": case.plant,
        "controller": name,
        "split": case.split,
        "case": case.label,
        "joint": -1 if case.joint is None else case.joint,
        "factor": case.factor,
        "onset": case.onset,
        "seed": case.seed,
        "healthy": case.joint is None,
        "feasible": feas.recoverable,
        "why": feas.reason,
        "status": "ok",
        "error": "",
        "recovered": False,
        "recover_time": math.inf,
        "worst_after": math.nan,
        "iae_after": math.nan,
        "peak_effort": math.nan,
        "max_rate": math.nan,
        "chattering": math.nan,
        "energy": math.nan,
    }
    preset = preset_of(case.robot, case.plant, case.seed)
    q0, v0, _ = ref.evaluate(0.0)
    try:
        latency = 0.0 if preset is None else preset.latency
        drive = None if preset is None else preset.actuators
        ctrl = family(name).make(model, DT, params, latency=latency, drive=drive)
        res = simulate(
            model,
            ctrl,
            ref,
            duration=DURATION,
            dt=DT,
            faults=faults,
            disturbance=case.disturbance(),
            q0=q0,
            v0=v0,
            plant=plant,
            actuators=None if preset is None else preset.actuators,
            sensors=None if preset is None else preset.sensors,
            progress=False,
        )
        start = case.onset if case.joint is not None else 1.0
        times = [
            res.settling_time(
                j, start=start, position_band=BANDS[0], speed_band=BANDS[1], min_hold=MIN_HOLD
            )
            for j in range(model.nv)
        ]
        w = res.window(start)
        zmax = np.abs(res.z[w]).max(axis=1)
        lim = model.effort_limit
        row.update(
            recovered=bool(math.isfinite(max(times))),
            recover_time=float(max(times)),
            worst_after=float(zmax.max()),
            iae_after=float(zmax.sum() * DT),
            peak_effort=float((np.abs(res.tau_applied) / lim).max()),
            max_rate=float(np.abs(np.diff(res.tau_cmd, axis=0)).max() / DT),
            chattering=float(res.chattering_index().sum()),
            energy=float(res.control_energy().sum()),
        )
    except DivergenceError as exc:
        row.update(status="diverged", error=str(exc))
    except Interrupted:  # a signal stops the tuning or the evaluation: no row for this run
        raise
    except Exception as exc:  # a failed run is a row; the report counts them apart
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}")
    row["cost"] = cost(row)
    row["wall_time"] = time.perf_counter() - t0
    return row
