"""One tuning procedure for every controller: the same budget, scenarios, objective and optimiser.

For a robot and a plant, each family of :mod:`~ftc_pin.studies.benchmark.families`
is tuned by Optuna's TPE sampler (seeded) over its log-scaled box:

- budget: ``trials`` evaluations of the objective per family, the first being
  the ``for_robot`` point itself (so tuning can only improve on it);
- objective: the mean :func:`~ftc_pin.studies.benchmark.evaluate.cost` over the
  training cases (:func:`~ftc_pin.studies.benchmark.cases.cases` ``"train"``),
  i.e. ``trials x len(train cases)`` simulations per family;
- every trial is stored as it finishes (``<out>/<robot>_<plant>/<family>/NNN.json``),
  sealed (:mod:`~ftc_pin.studies.provenance`) for its robot, plant, family, box
  and seed, so an interrupted tuning resumes: stored trials that the code in use
  computed for the same tuning are given back to the sampler; a broken, edited,
  foreign or stale one is renamed (``NNN.bad``, ``.foreign``, ``.stale``) and its
  trial is run again.

The families are tuned in parallel on the shared runner, one family per worker.
The best parameters are written as a preset with their provenance (command,
budget, objective, seed, date) to ``<out>/presets.json``, sealed for the tuning
plan (:func:`tuning_plan`).
"""

from __future__ import annotations

import datetime
import json
import math
import os
import platform
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ...exceptions import ArgumentError, FtcPinError
from ..provenance import digest, seal, why_not_current
from ..runner import run_all
from .cases import cases
from .evaluate import run_case
from .families import FAMILIES, family

__all__ = ["MAX_TRIALS", "OBJECTIVE", "load_presets", "tune", "tune_family", "tuning_plan"]

#: the largest tuning budget per controller (each trial runs every training case)
MAX_TRIALS = 100_000

OBJECTIVE = (
    "mean over the training cases of: worst |z| after the fault onset [rad, capped at 1] "
    "+ 1 if not recovered (|z| <= 0.02 rad and |z'| <= 0.5 rad/s for good, >= 1 s) "
    "+ 10 if the run diverged"
)


def _optuna():
    try:
        import optuna
    except ImportError:  # pragma: no cover - an extra
        raise FtcPinError("tuning needs optuna: pip install 'ftc_pin[tune]'") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def _write(path: Path, obj: Any) -> None:
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(obj, indent=1, default=float))
    os.replace(tmp, path)


def tuning_plan(
    robots: Sequence[str], plants: Sequence[str], controllers: Sequence[str], trials: int, seed: int
) -> str:
    """The digest of a tuning: what :func:`tune` was asked, with each family's box."""
    boxes = {n: family(n).space for n in controllers}
    return digest(
        {
            "robots": list(robots),
            "plants": list(plants),
            "boxes": boxes,
            "trials": trials,
            "seed": seed,
            "objective": OBJECTIVE,
        }
    )


def _trial_plan(robot: str, plant: str, name: str, space: Any, seed: int) -> str:
    return digest({"robot": robot, "plant": plant, "family": name, "box": space, "seed": seed})


def _stored_trials(folder: Path, plan: str) -> list[dict[str, Any]]:
    """The trials of ``folder`` the code in use computed for ``plan``; the others renamed."""
    done, apart = [], {}
    for p in sorted(folder.glob("[0-9][0-9][0-9].json")):
        try:
            rec = json.loads(p.read_text())
            why = why_not_current(rec, plan)
            kind, reason = ("ok", "") if why is None else why
            if why is None:
                rec["params"] = {str(k): float(v) for k, v in rec["params"].items()}
                rec["cost"] = float(rec["cost"])
                rec["number"] = int(rec["number"])
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            kind, reason = "bad", f"not a trial record ({type(exc).__name__}: {exc})"
        if kind == "ok":
            done.append(rec)
            continue
        suffix = "bad" if kind in ("unsealed", "edited") else kind
        os.replace(p, p.with_suffix(f".{suffix}"))
        apart.setdefault(reason, []).append(p.name)
    for reason, names in apart.items():
        warnings.warn(
            f"{folder}: {len(names)} trial(s) set apart ({', '.join(names[:3])}"
            f"{' ...' if len(names) > 3 else ''}): {reason}; run again",
            stacklevel=2,
        )
    return done


def tune_family(args: tuple[str, str, str, int, int, str]) -> dict[str, Any]:
    """Tune one family (runs in one process): ``(robot, plant, family, trials, seed, out)``."""
    robot, plant, name, trials, seed, out = args
    optuna = _optuna()
    fam = family(name)
    train = cases(robot, plant, "train")
    folder = Path(out) / f"{robot}_{plant}" / name.replace(" ", "_")
    folder.mkdir(parents=True, exist_ok=True)
    dists = {
        k: optuna.distributions.FloatDistribution(lo, hi, log=True)
        for k, (lo, hi, _) in fam.space.items()
    }
    study = optuna.create_study(direction="minimize", sampler=optuna.samplers.TPESampler(seed=seed))
    plan = _trial_plan(robot, plant, name, fam.space, seed)
    done = _stored_trials(folder, plan)
    for rec in done:
        study.add_trial(
            optuna.trial.create_trial(params=rec["params"], distributions=dists, value=rec["cost"])
        )
    if not any(r["number"] == 0 for r in done):
        study.enqueue_trial({k: v[2] for k, v in fam.space.items()})
    taken = {r["number"] for r in done}
    free = (n for n in range(len(taken) + trials + 1) if n not in taken)  # set-apart ones first
    while len(done) < trials:
        number = next(free)
        trial = study.ask(dists)
        rows = [run_case((name, trial.params, c)) for c in train]
        value = sum(r["cost"] for r in rows) / len(rows)
        study.tell(trial, value)
        rec = {
            "number": number,
            "params": trial.params,
            "cost": value,
            "recovered": sum(bool(r["recovered"]) for r in rows if not r["healthy"]),
            "runs": len(rows),
        }
        _write(folder / f"{number:03d}.json", seal(rec, plan))
        done.append(rec)
    done.sort(key=lambda r: r["number"])
    best = min(done, key=lambda r: r["cost"])
    return {
        "robot": robot,
        "plant": plant,
        "controller": name,
        "params": best["params"],
        "cost": best["cost"],
        "for_robot_cost": done[0]["cost"] if done[0]["number"] == 0 else math.nan,
        "trials": len(done),
        "train_runs": len(train),
    }


def tune(
    robots: Sequence[str],
    plants: Sequence[str],
    out: str | Path,
    *,
    controllers: Sequence[str] | None = None,
    trials: int = 16,
    seed: int = 0,
    workers: int | None = None,
    command: str = "",
    progress: bool | None = None,
) -> dict[str, Any]:
    """Tune every controller on every robot and plant with the same budget; write the presets.

    Returns the presets document (also written to ``<out>/presets.json``).
    """
    if isinstance(trials, bool) or not isinstance(trials, int) or not 1 <= trials <= MAX_TRIALS:
        raise ArgumentError("trials", trials, f"an integer in [1, MAX_TRIALS = {MAX_TRIALS}]")
    names = list(controllers or FAMILIES)
    for n in names:
        family(n)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    items = [(r, p, n, trials, seed, str(out)) for r in robots for p in plants for n in names]
    results = [None] * len(items)
    for i, res in run_all(tune_family, items, workers=workers, desc="tune", progress=progress):
        results[i] = res
    doc = {
        "provenance": {
            "command": command,
            "budget": f"{trials} trials per controller, each on every training case",
            "objective": OBJECTIVE,
            "optimiser": "optuna TPESampler, log-scaled boxes around the for_robot point",
            "seed": seed,
            "date": datetime.date.today().isoformat(),
            "python": platform.python_version(),
        },
        "presets": results,
    }
    doc = seal(doc, tuning_plan(robots, plants, names, trials, seed))
    _write(out / "presets.json", doc)
    return doc


def load_presets(path: str | Path) -> dict[tuple[str, str, str], dict[str, float]]:
    """``{(robot, plant, controller): params}`` from a presets file written by :func:`tune`."""
    doc = json.loads(Path(path).read_text())
    out = {}
    for p in doc["presets"]:
        if not math.isfinite(p["cost"]):
            continue
        out[(p["robot"], p["plant"], p["controller"])] = p["params"]
    return out
