"""One tuning procedure for every controller: the same budget, scenarios, objective and optimiser.

For a robot and a plant, each family of :mod:`~ftc_pin.studies.benchmark.families`
is tuned by Optuna's TPE sampler (seeded) over its log-scaled box:

- budget: per family and optimiser seed, trials until the best cost has not
  improved for ``patience`` trials (after at least ``min_trials``), at most
  ``trials``; the first trial is the ``for_robot`` point itself (so tuning can
  only improve on it); ``seeds`` optimiser seeds per family, the preset being
  the best of them, the others reported as the spread;
- objective: the mean :func:`~ftc_pin.studies.benchmark.evaluate.cost` over the
  training cases (:func:`~ftc_pin.studies.benchmark.cases.cases` ``"train"``),
  i.e. ``trials x len(train cases)`` simulations per family;
- every trial is stored as it finishes
  (``<out>/<robot>_<plant>/<family>/seed<S>/NNN.json``),
  sealed (:mod:`~ftc_pin.studies.provenance`) for its robot, plant, family, box
  and seed, so an interrupted tuning resumes: stored trials that the code in use
  computed for the same tuning are given back to the sampler; a broken, edited,
  foreign or stale one is renamed (``NNN.bad``, ``.foreign``, ``.stale``) and its
  trial is run again.

The families are tuned together on one pool of the shared runner: the pool
holds the training runs of one trial of every unfinished family, longest first,
and a family's next trial starts as soon as its last run is in, so that every
core stays busy; a family's trials, their order and numbers are the same
whatever the number of workers.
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

from ..._atomic import write_text
from ...exceptions import ArgumentError, FtcPinError
from ..provenance import digest, seal, why_not_current
from ..runner import Progress, Runner
from .cases import cases
from .evaluate import run_case
from .families import FAMILIES, family

__all__ = [
    "MAX_TRIALS",
    "MIN_TRIALS",
    "PATIENCE",
    "SEEDS",
    "TRIALS",
    "OBJECTIVE",
    "FamilyTuning",
    "load_presets",
    "tune",
    "tune_family",
    "tuning_plan",
]

#: the largest tuning budget per controller (each trial runs every training case)
MAX_TRIALS = 100_000
#: the benchmark's stopping rule (``ftc-pin benchmark`` and ``ftc-pin tune``'s defaults):
#: stop when the best cost has not improved for PATIENCE trials, after at least
#: MIN_TRIALS, at most TRIALS; SEEDS optimiser seeds per controller. It was 10, 15 and
#: 60 until the fourth tuning, whose SMC seeds ended at costs 0.210, 0.006 and 0.211
PATIENCE, MIN_TRIALS, TRIALS, SEEDS = 20, 30, 100, 3

OBJECTIVE = (
    "mean over the training cases of: worst |z| from the fault onset to the end of the "
    "motion [rad, capped at 1] + 1 if not recovered (|z| <= 0.02 rad and |z'| <= 0.1 rad/s "
    "for good while the reference moves, from at least 0.5 s before its end) + 10 if the "
    "run was aborted by the robot's rules, diverged or failed"
)

#: TPE's random start-up trials (after the for_robot point)
STARTUP = 5

#: a parameter this close to an edge of its box (fraction of the box's log-width) binds there
BIND_FRACTION = 0.03


def _optuna():
    try:
        import optuna
    except ImportError:  # pragma: no cover - an extra
        raise FtcPinError("tuning needs optuna: pip install 'ftc_pin[tune]'") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def _write(path: Path, obj: Any) -> None:
    write_text(path, json.dumps(obj, indent=1, default=float))


def tuning_plan(
    robots: Sequence[str],
    plants: Sequence[str],
    controllers: Sequence[str],
    trials: int,
    seed: int,
    seeds: int = 1,
    patience: int | None = None,
    min_trials: int = 1,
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
            "seeds": seeds,
            "patience": patience,
            "min_trials": min_trials,
            "startup": STARTUP,
            "objective": OBJECTIVE,
        }
    )


def _trial_plan(robot: str, plant: str, name: str, space: Any, seed: int) -> str:
    return digest(
        {
            "robot": robot,
            "plant": plant,
            "family": name,
            "box": space,
            "seed": seed,
            "startup": STARTUP,
            "objective": OBJECTIVE,
        }
    )


def binding(name: str, params: dict[str, float]) -> list[str]:
    """The parameters of ``params`` at an edge of family ``name``'s box, in words."""
    _m = math
    out = []
    for k, (lo, hi, _) in family(name).space.items():
        if k not in params:
            continue
        x = (_m.log(params[k]) - _m.log(lo)) / (_m.log(hi) - _m.log(lo))
        if x <= BIND_FRACTION:
            out.append(f"{k} at {params[k]:.3g} (low edge {lo:g})")
        elif x >= 1 - BIND_FRACTION:
            out.append(f"{k} at {params[k]:.3g} (high edge {hi:g})")
    return out


def _stored_trials(folder: Path, plan: str) -> list[dict[str, Any]]:
    """The trials of ``folder`` the code in use computed for ``plan``; the others renamed."""
    done, apart = [], {}
    trials = (p for p in folder.glob("[0-9]*.json") if p.stem.isdigit())
    for p in sorted(trials, key=lambda p: int(p.stem)):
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


class FamilyTuning:
    """The tuning of one family on one robot and plant, a trial at a time (ask, run, tell).

    The study and its stored trials live in this process; the trial's training runs
    can go anywhere (:func:`tune` runs every family's next trial on one pool). The
    trials, their order and their numbers do not depend on where the runs went.

    Args:
        robot, plant, name: the benchmark robot, plant and family.
        trials: the most trials; seed: the sampler's seed; out: the work folder.
        patience: stop when the best cost has not improved for this many trials
            (None: run all ``trials``); min_trials: but not before this many.
    """

    def __init__(
        self,
        robot: str,
        plant: str,
        name: str,
        trials: int,
        seed: int,
        out: str,
        patience: int | None = None,
        min_trials: int = 1,
    ):
        optuna = _optuna()
        self.robot, self.plant, self.name, self.trials = robot, plant, name, trials
        self.seed, self.patience, self.min_trials = seed, patience, min_trials
        fam = family(name)
        self.train = cases(robot, plant, "train")
        self.folder = Path(out) / f"{robot}_{plant}" / name.replace(" ", "_") / f"seed{seed}"
        self.folder.mkdir(parents=True, exist_ok=True)
        self._dists = {
            k: optuna.distributions.FloatDistribution(lo, hi, log=True)
            for k, (lo, hi, _) in fam.space.items()
        }
        self._study = optuna.create_study(
            direction="minimize",
            sampler=optuna.samplers.TPESampler(seed=seed, n_startup_trials=STARTUP),
        )
        self._plan = _trial_plan(robot, plant, name, fam.space, seed)
        self.done = _stored_trials(self.folder, self._plan)
        for rec in self.done:
            self._study.add_trial(
                optuna.trial.create_trial(
                    params=rec["params"], distributions=self._dists, value=rec["cost"]
                )
            )
        if not any(r["number"] == 0 for r in self.done):
            self._study.enqueue_trial({k: v[2] for k, v in fam.space.items()})
        taken = {r["number"] for r in self.done}
        # the set-apart numbers first
        self._free = (n for n in range(len(taken) + trials + 1) if n not in taken)
        self._asked: tuple[int, Any] | None = None

    @property
    def stagnant(self) -> int:
        """Trials since the best cost last improved (in the order of their numbers)."""
        costs = [r["cost"] for r in sorted(self.done, key=lambda r: r["number"])]
        if not costs:
            return 0
        best = min(range(len(costs)), key=lambda i: (costs[i], i))
        return len(costs) - 1 - best

    @property
    def converged(self) -> bool:
        """Whether the stopping rule (not the budget) ended the tuning."""
        return (
            self.patience is not None
            and len(self.done) >= self.min_trials
            and self.stagnant >= self.patience
        )

    @property
    def finished(self) -> bool:
        """Whether the budget is spent or the best cost has stopped improving."""
        return len(self.done) >= self.trials or self.converged

    def ask(self) -> list[tuple[str, dict[str, float], Any]]:
        """The next trial's runs: one :func:`run_case` job per training case."""
        trial = self._study.ask(self._dists)
        self._asked = (next(self._free), trial)
        return [(self.name, trial.params, c) for c in self.train]

    def tell(self, rows: Sequence[dict[str, Any]]) -> None:
        """The asked trial's rows, in the order of :meth:`ask`: its cost, stored and sealed."""
        if self._asked is None:
            raise FtcPinError(f"{self.name}: tell() without a trial asked (call ask() first)")
        number, trial = self._asked
        self._asked = None
        value = sum(r["cost"] for r in rows) / len(rows)
        self._study.tell(trial, value)
        rec = {
            "number": number,
            "params": trial.params,
            "cost": value,
            "recovered": sum(bool(r["recovered"]) for r in rows if not r["healthy"]),
            "runs": len(rows),
        }
        _write(self.folder / f"{number:03d}.json", seal(rec, self._plan))
        self.done.append(rec)

    def result(self) -> dict[str, Any]:
        """The preset: the best trial's parameters and cost, the for_robot point's, the curve."""
        done = sorted(self.done, key=lambda r: r["number"])
        best = min(done, key=lambda r: (r["cost"], r["number"]))
        return {
            "robot": self.robot,
            "plant": self.plant,
            "controller": self.name,
            "seed": self.seed,
            "params": best["params"],
            "cost": best["cost"],
            "best_trial": best["number"],
            "for_robot_cost": done[0]["cost"] if done[0]["number"] == 0 else math.nan,
            "trials": len(done),
            "converged": self.converged,
            "curve": [r["cost"] for r in done],
            "binds": binding(self.name, best["params"]),
            "box": {k: [lo, hi] for k, (lo, hi, _) in family(self.name).space.items()},
            "train_runs": len(self.train),
        }


def tune_family(args: tuple[str, str, str, int, int, str]) -> dict[str, Any]:
    """Tune one family in this process: ``(robot, plant, family, trials, seed, out)``."""
    t = FamilyTuning(*args)
    while not t.finished:
        t.tell([run_case(job) for job in t.ask()])
    return t.result()


def tune(
    robots: Sequence[str],
    plants: Sequence[str],
    out: str | Path,
    *,
    controllers: Sequence[str] | None = None,
    trials: int = 16,
    seed: int = 0,
    seeds: int = 1,
    patience: int | None = None,
    min_trials: int = 1,
    workers: int | None = None,
    scheduler: str | None = None,
    scheduler_timeout: float = 10.0,
    command: str = "",
    progress: bool | None = None,
) -> dict[str, Any]:
    """Tune every controller on every robot and plant with the same budget; write the presets.

    Each family is tuned ``seeds`` times (optimiser seeds ``seed``, ``seed + 1``, ...);
    its preset is the best of them, and every seed's result is kept (``"seeds"``).
    The training runs go to ``workers`` local processes, or to the Dask cluster at
    ``scheduler`` (``tcp://host:8786``): the trials, and so the presets, are the same.

    Returns the presets document (also written to ``<out>/presets.json``).
    """
    if isinstance(trials, bool) or not isinstance(trials, int) or not 1 <= trials <= MAX_TRIALS:
        raise ArgumentError("trials", trials, f"an integer in [1, MAX_TRIALS = {MAX_TRIALS}]")
    names = list(controllers or FAMILIES)
    for n in names:
        family(n)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if isinstance(seeds, bool) or not isinstance(seeds, int) or not 1 <= seeds <= 100:
        raise ArgumentError("seeds", seeds, "an integer in [1, 100]")
    tunings = [
        FamilyTuning(r, p, n, trials, seed + k, str(out), patience, min_trials)
        for r in robots
        for p in plants
        for n in names
        for k in range(seeds)
    ]
    _run_trials(tunings, workers, progress, scheduler, scheduler_timeout)
    results = []
    for i in range(0, len(tunings), seeds):
        per_seed = [t.result() for t in tunings[i : i + seeds]]
        best = min(per_seed, key=lambda r: (r["cost"], r["seed"]))
        results.append({**best, "seeds": per_seed})
    stop = (
        f"until the best cost has not improved for {patience} trials (at least {min_trials}), "
        f"at most {trials}"
        if patience is not None
        else f"{trials} trials"
    )
    doc = {
        "provenance": {
            "command": command,
            "budget": f"per controller and optimiser seed: {stop}, each trial on every "
            f"training case; {seeds} optimiser seed(s) per controller, the preset the best",
            "objective": OBJECTIVE,
            "optimiser": f"optuna TPESampler ({STARTUP} random start-up trials after the "
            "for_robot point), log-scaled boxes around the for_robot point",
            "seed": seed,
            "date": datetime.date.today().isoformat(),
            "python": platform.python_version(),
        },
        "presets": results,
    }
    doc = seal(doc, tuning_plan(robots, plants, names, trials, seed, seeds, patience, min_trials))
    _write(out / "presets.json", doc)
    return doc


def _run_trials(
    tunings: Sequence[FamilyTuning],
    workers: int | None,
    progress: bool | None,
    scheduler: str | None = None,
    scheduler_timeout: float = 10.0,
):
    """Every family's trials on one pool: a family's next trial starts when its last run is in.

    The pool holds the training runs of one trial of every unfinished family (the
    longest first), so no core waits for a round to end; each family's trials stay in
    order, so the results are those of tuning the families one after the other.
    """
    left = sum((t.trials - len(t.done)) * len(t.train) for t in tunings if not t.finished)
    bar = Progress(left, "tune", enabled=progress)
    rows: dict[int, list[Any]] = {}

    def trial_jobs(ti: int) -> list[tuple[tuple[int, int], Any]]:
        jobs = tunings[ti].ask()
        rows[ti] = [None] * len(jobs)
        return sorted(
            (((ti, j), job) for j, job in enumerate(jobs)), key=lambda kv: -kv[1][2].cost()
        )

    def more(key: tuple[int, int], row: Any) -> list[tuple[tuple[int, int], Any]]:
        ti, j = key
        rows[ti][j] = row
        bar.update()
        if any(r is None for r in rows[ti]):
            return []
        t = tunings[ti]
        t.tell(rows.pop(ti))
        return [] if t.finished else trial_jobs(ti)

    first = [x for ti, t in enumerate(tunings) if not t.finished for x in trial_jobs(ti)]
    first.sort(key=lambda kv: -kv[1][2].cost())
    try:
        with Runner(
            workers=workers, scheduler=scheduler, scheduler_timeout=scheduler_timeout
        ) as runner:
            for _ in runner.stream(run_case, first, more):
                pass
    finally:
        bar.close()


def load_presets(path: str | Path) -> dict[tuple[str, str, str], dict[str, float]]:
    """``{(robot, plant, controller): params}`` from a presets file written by :func:`tune`."""
    doc = json.loads(Path(path).read_text())
    out = {}
    for p in doc["presets"]:
        if not math.isfinite(p["cost"]):
            continue
        out[(p["robot"], p["plant"], p["controller"])] = p["params"]
    return out
