"""``ftc-pin tune`` and ``ftc-pin benchmark``: the command-line face of the fair benchmark."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

from ...argtypes import positive_int
from ...exceptions import FtcPinError
from .cases import BENCH_ROBOTS, PLANTS
from .families import FAMILIES
from .report import evaluate_all, summarize, write_report
from .tune import load_presets, tune

__all__ = ["add_parsers"]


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
        default=["two_link", "panda"],
        help=f"comma-separated, of {', '.join(BENCH_ROBOTS)} (default: two_link,panda)",
    )
    p.add_argument(
        "--plants",
        type=_list(PLANTS),
        default=list(PLANTS),
        help="comma-separated, of ideal,realistic (default: both)",
    )
    p.add_argument(
        "--controllers",
        type=_list(tuple(FAMILIES)),
        default=None,
        help=f"comma-separated, of {', '.join(FAMILIES)} (default: all)",
    )
    p.add_argument("--out", default="benchmark-out", help="work folder (default: benchmark-out)")
    p.add_argument("--workers", type=positive_int, default=None, help="processes (default: all)")
    p.add_argument("--trials", type=positive_int, default=16, help="tuning budget per controller")
    p.add_argument("--seed", type=int, default=0, help="seed of the optimiser")


def _tune(args: argparse.Namespace) -> int:
    command = "ftc-pin " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    doc = tune(
        args.robots,
        args.plants,
        args.out,
        controllers=args.controllers,
        trials=args.trials,
        seed=args.seed,
        workers=args.workers,
        command=command,
    )
    for p in doc["presets"]:
        print(
            f"{p['robot']:>9} {p['plant']:>9} {p['controller']:>15}: cost {p['cost']:.3f} "
            f"(for_robot {p['for_robot_cost']:.3f}) params {json.dumps(p['params'])}"
        )
    print(f"presets: {Path(args.out) / 'presets.json'}")
    return 0


_BOOLS = ("healthy", "feasible", "recovered")
_TEXT = (
    "robot",
    "plant",
    "controller",
    "split",
    "case",
    "why",
    "status",
    "error",
    "tuning",
    "params",
)


def _write_rows(path: Path, rows: list[dict]) -> None:
    import csv

    with open(path, "w", newline="") as f:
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
                elif k in ("joint", "seed"):
                    out[k] = int(v)
                else:
                    out[k] = float(v) if v != "" else float("nan")
            rows.append(out)
    return rows


def _canonical_command(argv: list[str]) -> str:
    """The command that regenerates the page (without --log and --report-only)."""
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
            continue
        if a == "--log":
            skip = True
            continue
        if a.startswith("--log=") or a == "--report-only":
            continue
        out.append(a)
    return "ftc-pin " + " ".join(shlex.quote(a) for a in out)


def _benchmark(args: argparse.Namespace) -> int:
    command = _canonical_command(sys.argv[1:])
    out = Path(args.out)
    presets_path = out / "presets.json"
    timing_path = out / "timing.json"
    timing = json.loads(timing_path.read_text()) if timing_path.exists() else {}
    if args.report_only:
        rows = _read_rows(out / "held_out.csv")
    else:
        t_tune = time.perf_counter()
        if args.retune or not presets_path.exists():
            tune(
                args.robots,
                args.plants,
                out,
                controllers=args.controllers,
                trials=args.trials,
                seed=args.seed,
                workers=args.workers,
                command=command,
            )
            timing["tune_s"] = time.perf_counter() - t_tune
        t_eval = time.perf_counter()
        rows = evaluate_all(
            load_presets(presets_path),
            args.robots + list(args.untuned_robots or []),
            args.plants,
            controllers=args.controllers,
            workers=args.workers,
        )
        _write_rows(out / "held_out.csv", rows)
        timing["eval_s"] = time.perf_counter() - t_eval
        timing_path.write_text(json.dumps(timing))
    doc = json.loads(presets_path.read_text())
    summary = summarize(rows)
    if args.doc:
        path = write_report(summary, doc, args.doc, command=command, timing=timing, rows=rows)
        print(f"wrote {path}")
    for s in summary:
        print(
            f"{s['robot']:>9} {s['plant']:>9} {s['controller']:>15} {s['tuning']:>20}: "
            f"{s['recovered']}/{s['recoverable runs']} rate {s['rate']} "
            f"median worst {s['median worst |z| after fault [rad]']}"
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
