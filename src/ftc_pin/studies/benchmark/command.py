"""``ftc-pin tune`` and ``ftc-pin benchmark``: the command-line face of the fair benchmark."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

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


def _positive(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"{n}: expected an integer >= 1")
    return n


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
    p.add_argument("--workers", type=_positive, default=None, help="processes (default: all)")
    p.add_argument("--trials", type=_positive, default=16, help="tuning budget per controller")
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


def _benchmark(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    command = "ftc-pin " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    out = Path(args.out)
    presets_path = out / "presets.json"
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
    doc = json.loads(presets_path.read_text())
    rows = evaluate_all(
        load_presets(presets_path),
        args.robots,
        args.plants,
        controllers=args.controllers,
        workers=args.workers,
    )
    import csv

    with open(out / "held_out.csv", "w", newline="") as f:
        w = csv.DictWriter(
            f, fieldnames=[k for k in rows[0] if k != "wall_time"], extrasaction="ignore"
        )
        w.writeheader()
        w.writerows(rows)
    summary = summarize(rows)
    if args.doc:
        path = write_report(
            summary, doc, args.doc, command=command, wall_time=time.perf_counter() - t0
        )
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
    p.add_argument("--doc", default=None, help="write the Markdown report here")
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
