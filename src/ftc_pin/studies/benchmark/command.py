"""``ftc-pin tune`` and ``ftc-pin benchmark``: the command-line face of the fair benchmark."""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shlex
import sys
import time
from pathlib import Path
from typing import Any

from ..._atomic import replacing, write_text
from ...argtypes import (
    add_scheduler_arguments,
    out_dir,
    positive_int,
    scheduler_options,
    seed,
)
from ...exceptions import FtcPinError
from ..provenance import digest, seal, stamp, why_not_current
from .cases import BENCH_ROBOTS, PLANTS
from .curves import tuning_figure
from .families import DEFAULT_FAMILIES, FAMILIES
from .page import write_report
from .report import evaluate_all, summarize
from .tune import MAX_TRIALS, MIN_TRIALS, PATIENCE, SEEDS, TRIALS, load_presets, tune, tuning_plan

__all__ = ["add_parsers"]


def _trials(text: str) -> int:
    """``--trials``: an integer in [1, MAX_TRIALS]."""
    n = positive_int(text)
    if n > MAX_TRIALS:
        raise argparse.ArgumentTypeError(f"{n}: expected at most MAX_TRIALS = {MAX_TRIALS} trials")
    return n


def _list(choices):
    def parse(text: str) -> list[str]:
        items = [x.strip() for x in text.split(",") if x.strip()]
        bad = [x for x in items if x not in choices]
        if bad or not items:
            raise argparse.ArgumentTypeError(
                f"{text!r}: expected a comma-separated list of {', '.join(choices)}"
            )
        return items

    return parse


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--robots",
        type=_list(tuple(BENCH_ROBOTS)),
        default=["panda"],
        help=f"comma-separated, of {', '.join(BENCH_ROBOTS)} (default: panda)",
    )
    p.add_argument(
        "--plants",
        type=_list(PLANTS),
        default=["faithful"],
        help=f"the plants to tune on, comma-separated, of {','.join(PLANTS)} (default: faithful)",
    )
    p.add_argument(
        "--controllers",
        type=_list(tuple(FAMILIES)),
        default=list(DEFAULT_FAMILIES),
        help=f"comma-separated, of {', '.join(FAMILIES)} (default: {','.join(DEFAULT_FAMILIES)})",
    )
    p.add_argument(
        "--out",
        type=out_dir,  # checked at parsing, not after the first trial
        default="benchmark-out",
        help="work folder (default: benchmark-out)",
    )
    p.add_argument(
        "--workers", type=positive_int, default=None, help="local processes (default: all)"
    )
    add_scheduler_arguments(
        p, "run on the Dask cluster at this address, tcp://host:8786 (same results)"
    )
    p.add_argument(
        "--trials",
        type=_trials,
        default=TRIALS,
        help=f"most trials per controller and seed, at most {MAX_TRIALS} (default: {TRIALS})",
    )
    p.add_argument(
        "--patience",
        type=positive_int,
        default=PATIENCE,
        help="stop a tuning when its best cost has not improved for this many trials "
        f"(default: {PATIENCE})",
    )
    p.add_argument(
        "--min-trials",
        type=positive_int,
        default=MIN_TRIALS,
        help=f"but not before this many trials (default: {MIN_TRIALS})",
    )
    p.add_argument(
        "--seeds",
        type=positive_int,
        default=SEEDS,
        help=f"optimiser seeds per controller (default: {SEEDS})",
    )
    p.add_argument("--seed", type=seed, default=0, help="the first optimiser seed (0 to 2**32 - 1)")


def _where(args: argparse.Namespace) -> dict[str, Any]:
    """Where the runs go: ``workers``, or the Dask ``scheduler`` (checked together)."""
    return {"workers": args.workers, **scheduler_options(args)}


def _tune(args: argparse.Namespace) -> int:
    command = "ftc-pin " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    doc = tune(
        args.robots,
        args.plants,
        args.out,
        controllers=args.controllers,
        trials=args.trials,
        seed=args.seed,
        seeds=args.seeds,
        patience=args.patience,
        min_trials=args.min_trials,
        **_where(args),
        command=command,
    )
    for p in doc["presets"]:
        print(
            f"{p['robot']:>9} {p['plant']:>9} {p['controller']:>15}: cost {p['cost']:.3f} "
            f"(for_robot {p['for_robot_cost']:.3f}) params {json.dumps(p['params'])}"
        )
    print(f"presets: {Path(args.out) / 'presets.json'}")
    return 0


_BOOLS = ("healthy", "feasible", "recovered", "rerun")
_TEXT = (
    "robot",
    "plant",
    "controller",
    "split",
    "case",
    "why",
    "status",
    "reflex",
    "error",
    "tuning",
    "params",
)
_INTS = ("joint", "seed", "path", "payload", "spread")


def _write_rows(path: Path, rows: list[dict]) -> None:
    import csv

    with replacing(path) as tmp, open(tmp, "w", newline="") as f:
        w = csv.DictWriter(
            f, fieldnames=[k for k in rows[0] if k != "wall_time"], extrasaction="ignore"
        )
        w.writeheader()
        w.writerows(rows)


def _read_rows(path: Path) -> list[dict]:
    """The rows of ``held_out.csv`` with their types back (bool, int, float, inf)."""
    import csv

    if not path.exists():
        raise FtcPinError(
            f"{path}: no held-out rows yet; run ftc-pin benchmark without --report-only"
        )
    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            out: dict = {}
            for k, v in r.items():
                if k in _BOOLS:
                    out[k] = v == "True"
                elif k in _TEXT:
                    out[k] = v
                elif k in _INTS:
                    out[k] = int(v)
                else:
                    out[k] = float(v) if v != "" else float("nan")
            rows.append(out)
    return rows


def _held_out_plan(args: argparse.Namespace, presets_doc: dict) -> str:
    """The digest of a held-out evaluation: the presets it evaluates and what it was asked."""
    return digest(
        {
            "presets": presets_doc.get("presets"),
            "robots": args.robots,
            "untuned_robots": list(args.untuned_robots or []),
            "plants": args.plants,
            "transfer_plants": args.transfer_plants,
            "controllers": args.controllers,
            "untuned": args.untuned,
            "fragile": not args.no_fragile,
        }
    )


def _write_held_out(out: Path, rows: list[dict], plan: str) -> None:
    """``held_out.csv`` and its seal ``held_out.json`` (the CSV's SHA-256, the plan, the code)."""
    path = out / "held_out.csv"
    _write_rows(path, rows)
    seal_doc = seal(
        {
            "file": path.name,
            "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
            "rows": len(rows),
        },
        plan,
    )
    write_text(out / "held_out.json", json.dumps(seal_doc, indent=1))


def _check_held_out(out: Path, plan: str) -> None:
    """Refuse held-out rows that the code in use did not compute for this plan."""
    path, seal_path = out / "held_out.csv", out / "held_out.json"
    again = "; rerun without --report-only to compute them"
    if not path.exists():
        return  # _read_rows says so
    try:
        doc = json.loads(seal_path.read_text())
    except FileNotFoundError:
        raise FtcPinError(f"{seal_path}: missing, so {path} proves nothing{again}") from None
    except (OSError, ValueError) as exc:
        raise FtcPinError(f"{seal_path}: not readable ({exc}){again}") from None
    if not isinstance(doc, dict):
        raise FtcPinError(f"{seal_path}: not a seal{again}")
    why = why_not_current(doc, plan)
    if why is not None:
        raise FtcPinError(f"{path}: {why.reason}{again}")
    if doc.get("sha256") != hashlib.sha256(path.read_bytes()).hexdigest():
        raise FtcPinError(f"{path}: edited after it was computed (its SHA-256 differs){again}")


def _presets_current(path: Path, plan: str) -> bool:
    """Whether ``presets.json`` may be reused for this tuning plan; says why not."""
    if not path.exists():
        return False
    try:
        doc = json.loads(path.read_text())
        why = why_not_current(doc, plan) if isinstance(doc, dict) else "not a presets file"
    except (OSError, ValueError) as exc:
        why = f"not readable ({exc})"
    if why is None:
        return True
    reason = why if isinstance(why, str) else why.reason
    os.replace(path, path.with_suffix(".json.stale"))
    print(f"{path}: {reason}; moved to {path.name}.stale, tuning again", file=sys.stderr)
    return False


def _canonical_command(argv: list[str]) -> str:
    """The command that regenerates the page (without --log, --report-only and where the runs
    went: --scheduler, --scheduler-timeout; the results do not depend on them)."""
    out, skip = [], False
    valued = ("--log", "--scheduler", "--scheduler-timeout")
    for a in argv:
        if skip:
            skip = False
            continue
        if a in valued:
            skip = True
            continue
        if a.startswith(tuple(f"{v}=" for v in valued)) or a == "--report-only":
            continue
        out.append(a)
    return "ftc-pin " + " ".join(shlex.quote(a) for a in out)


def _benchmark(args: argparse.Namespace) -> int:
    command = _canonical_command(sys.argv[1:])
    out = Path(args.out)
    presets_path = out / "presets.json"
    timing_path = out / "timing.json"
    timing = json.loads(timing_path.read_text()) if timing_path.exists() else {}
    names = list(args.controllers or FAMILIES)
    plan = tuning_plan(
        args.robots,
        args.plants,
        names,
        args.trials,
        args.seed,
        args.seeds,
        args.patience,
        args.min_trials,
    )
    if args.report_only:
        if not presets_path.exists():
            raise FtcPinError(f"{presets_path}: no presets; run ftc-pin benchmark first")
        _check_held_out(out, _held_out_plan(args, json.loads(presets_path.read_text())))
        rows = _read_rows(out / "held_out.csv")
    else:
        t_tune = time.perf_counter()
        if args.retune or not _presets_current(presets_path, plan):
            tune(
                args.robots,
                args.plants,
                out,
                controllers=args.controllers,
                trials=args.trials,
                seed=args.seed,
                seeds=args.seeds,
                patience=args.patience,
                min_trials=args.min_trials,
                **_where(args),
                command=command,
            )
            timing["tune_s"] = time.perf_counter() - t_tune
        t_eval = time.perf_counter()
        rows = evaluate_all(
            load_presets(presets_path),
            args.robots,
            args.plants,
            controllers=args.controllers,
            transfer_plants=[p for p in args.transfer_plants if p not in args.plants],
            untuned=args.untuned,
            fragile=not args.no_fragile,
            **_where(args),
        )
        if args.untuned_robots:
            rows += evaluate_all(
                {},
                list(args.untuned_robots),
                args.plants,
                controllers=args.controllers,
                untuned=True,
                fragile=False,
                **_where(args),
            )
        _write_held_out(out, rows, _held_out_plan(args, json.loads(presets_path.read_text())))
        timing["eval_s"] = time.perf_counter() - t_eval
        write_text(timing_path, json.dumps(timing))
    doc = json.loads(presets_path.read_text())
    summary = summarize(rows)
    if args.doc:
        held = json.loads((out / "held_out.json").read_text())
        line = stamp(held["plan_digest"], len(rows))
        fig = Path(args.doc).parent / "benchmark" / "tuning_curves.png"
        tuning_figure(doc, fig)
        path = write_report(
            summary,
            doc,
            args.doc,
            command=command,
            timing=timing,
            rows=rows,
            provenance=line,
            figure=fig.relative_to(Path(args.doc).parent).as_posix(),
        )
        print(f"wrote {path}")
    for s in summary:
        print(
            f"{s['robot']:>9} {s['plant']:>16} {s['controller']:>26} {s['tuning']:>20}: "
            f"{s['recovered']}/{s['recoverable runs']} rate {s['rate']} "
            f"median rms moving {s['median rms |z| moving [rad]']} aborted {s['aborted']} "
            f"fragile {s['fragile']}"
        )
    return 0


def add_parsers(sub) -> None:
    """Add ``tune`` and ``benchmark`` to the ``ftc-pin`` subcommands."""
    p = sub.add_parser("tune", help="tune every controller by the same procedure and budget")
    _common(p)
    p.set_defaults(func=_tune)
    p = sub.add_parser(
        "benchmark",
        help="tune (unless done) and evaluate every controller on held-out recoverable faults",
    )
    _common(p)
    p.add_argument("--retune", action="store_true", help="tune again even if presets exist")
    p.add_argument(
        "--transfer-plants",
        type=_list(PLANTS),
        default=["faithful_limited"],
        help="also evaluate on these plants with the presets tuned on the first of --plants "
        "(default: faithful_limited)",
    )
    p.add_argument(
        "--untuned",
        action="store_true",
        help="also evaluate every controller's for_robot design (labelled untuned)",
    )
    p.add_argument(
        "--no-fragile",
        action="store_true",
        help="skip the rerun of every test fault with another noise seed",
    )
    p.add_argument(
        "--untuned-robots",
        type=_list(tuple(BENCH_ROBOTS)),
        default=None,
        help="also evaluate these robots with every controller's for_robot design only "
        "(labelled untuned; no tuning budget is spent on them)",
    )
    p.add_argument("--doc", default=None, help="write the Markdown report here")
    p.add_argument(
        "--report-only",
        action="store_true",
        help="rewrite the report from the stored held-out rows (OUT/held_out.csv)",
    )
    p.set_defaults(func=_benchmark)


def main(argv: list[str] | None = None) -> int:  # pragma: no cover - python -m entry
    parser = argparse.ArgumentParser(prog="python -m ftc_pin.studies.benchmark")
    add_parsers(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except FtcPinError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
