"""The ``ftc-pin`` command line."""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from .argtypes import (
    add_scheduler_arguments,
    listen_host,
    positive_float,
    positive_int,
    scheduler_options,
)
from .argtypes import check_out_dir as _check_out_dir
from .argtypes import check_out_file as _check_out_file
from .argtypes import why as _why
from .exceptions import FtcPinError
from .robot.loading import BUNDLED_ROBOTS, load_robot
from .studies.runner import Interrupted

log = logging.getLogger("ftc_pin")


def _info(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot, gravity=args.gravity)
    print(robot.summary())
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from .studies.paper.reproduce import ReproductionSettings, reproduce, summary_text

    _check_out_dir(args.out)
    if args.doc is not None:
        _check_out_file(args.doc, "--doc", "reproduction.md", make_parents=True)
    settings = ReproductionSettings(dt=args.dt, substeps=args.substeps)
    if args.check_dt:  # the runs at dt / 2 too, before the first case starts
        ReproductionSettings(dt=args.dt / 2, substeps=args.substeps)
    rep = reproduce(
        args.out,
        settings,
        workers=args.workers,
        check_dt=args.check_dt,
        figures=not args.no_figures,
        progress=None,
    )
    if args.doc is not None:
        from .studies.paper.report import write_reproduction_doc

        rep.files.append(write_reproduction_doc(rep, Path(args.doc), Path(args.out)))
    print(summary_text(rep))
    return 0


def _animate_flags(args: argparse.Namespace) -> None:
    """Refuse (an argparse error) a flag that has no effect with the others given."""
    parser = args.animate_parser
    if not args.view:
        given = [f for f, v in (("--host", args.host), ("--speed", args.speed)) if v is not None]
        if given:
            verb = "acts" if len(given) == 1 else "act"
            parser.error(f"{' and '.join(given)} only {verb} with --view (the live viewer)")
    if args.robot == "panda":
        given = [f for f, v in (("--case", args.case), ("--gains", args.gains)) if v is not None]
        if given:
            verb = "chooses" if len(given) == 1 else "choose"
            parser.error(
                f"{' and '.join(given)} {verb} the two-link arm's paper case; --robot panda "
                "runs its own fault scenario (give --law and --dt to change it)"
            )


def _animate(args: argparse.Namespace) -> int:
    from .control.gains import DSMCGains
    from .control.registry import build_gains
    from .viewer import FaultViewer

    _animate_flags(args)
    host = "127.0.0.1" if args.host is None else args.host
    speed = 1.0 if args.speed is None else args.speed
    case = 2 if args.case is None else args.case
    gains_name = "two_link_tuned" if args.gains is None else args.gains
    _check_out_file(args.out, "--out")
    if args.robot == "panda":
        from .studies.panda import panda_fault_scenario

        law = args.law or "per_joint"
        gains = DSMCGains.panda_1khz() if law == "per_joint" else DSMCGains.two_link_tuned()
        dt = 1e-3 if args.dt is None else args.dt
        scenario = panda_fault_scenario(dt=dt, law=law, gains=gains)
    else:
        from .studies.paper.cases import paper_scenario

        gains = build_gains("adaptive_dsmc", gains_name)
        options = {"law": args.law} if args.law else {}
        dt = 1e-4 if args.dt is None else args.dt
        scenario = paper_scenario(case, gains, dt, **options)
    print(f"simulating {scenario.name} ...", flush=True)
    result = scenario.run(progress=None)
    # without --view no server is started: no port is opened, no address printed
    with FaultViewer(result.robot, meshes=args.meshes, live=args.view, host=host) as viewer:
        path = viewer.save_html(result, args.out, fps=args.fps, autoplay=not args.no_autoplay)
        how = (
            "press play in the Animations panel"
            if args.no_autoplay
            else "it plays on open and loops"
        )
        print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB): open it in a browser; {how}")
        if args.view:  # pragma: no cover - interactive
            print(f"live view at {viewer.url}")
            viewer.play(result, speed=speed)
    return 0


#: plans above this many scenarios, or this many seconds of estimated wall time, print
#: their estimate (:meth:`~ftc_pin.studies.campaign.Campaign.estimate`) before they start
_LARGE_PLAN = 200
_LONG_PLAN = 600.0


def _campaign(args: argparse.Namespace) -> int:
    """``ftc-pin campaign``: the warnings about a plan and a folder's rows, one line each."""
    import warnings

    from .studies.campaign.storage import RowWarning
    from .studies.campaign.validate import PlanWarning

    shown = warnings.showwarning
    said: set[str] = set()  # the plan is checked before and by the run: each warning once

    def one_line(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, (RowWarning, PlanWarning)):
            if str(message) not in said:
                said.add(str(message))
                print(f"ftc-pin: warning: {message}", file=sys.stderr, flush=True)
        else:
            shown(message, category, filename, lineno, file, line)

    with warnings.catch_warnings():
        warnings.showwarning = one_line
        return _campaign_command(args)


def _campaign_command(args: argparse.Namespace) -> int:
    from .studies.campaign import load_campaign, report, run_campaign

    if args.plan == "report":
        if not args.dir:
            raise SystemExit("ftc-pin campaign report: give the campaign folder")
        for path in report(args.dir):
            print(f"wrote {path}")
        print((Path(args.dir) / "summary.md").read_text())
        return 0
    from .exceptions import CampaignError
    from .studies.campaign.spec import MAX_SCENARIOS

    cluster = scheduler_options(args)
    campaign = load_campaign(args.plan)
    out = Path(args.out or f"campaign-{campaign.name}")
    _check_out_dir(str(out))
    try:  # the whole plan, before the first run (run_campaign checks it again: robots cached)
        campaign.check()
        estimate = campaign.estimate(keep_series=args.keep_series)
    except CampaignError as exc:
        raise CampaignError(f"{args.plan}: {exc}") from None
    workers = args.workers or os.cpu_count() or 1
    if estimate.scenarios > _LARGE_PLAN or estimate.wall_seconds(workers) > _LONG_PLAN:
        print(
            f"campaign {campaign.name}: {estimate.describe(workers)} "
            f"(the limit is {MAX_SCENARIOS} scenarios)",
            flush=True,
        )
    result = run_campaign(
        campaign,
        out,
        workers=args.workers,
        **cluster,
        keep_series=args.keep_series,
        retry_failed=not args.keep_failed,
        progress=None,
    )
    where = f"Dask cluster {args.scheduler}" if args.scheduler else "local process pool"
    status = result.table["status"] if len(result.table) else None
    failed = int(status.isin(["diverged", "failed"]).sum()) if status is not None else 0
    aborted = int((status == "aborted").sum()) if status is not None else 0
    print(
        f"{len(result.computed)} scenarios computed, {len(result.reused)} reused from {out}, "
        f"{aborted} aborted by the robot's rules, {failed} diverged or failed, on the "
        f"{where} in {result.wall_time:.1f} s"
    )
    print(result.summary().to_string(index=False))
    print(
        f"table: {out / 'results.csv'} and {out / 'results.parquet'}; "
        f"plots: ftc-pin campaign report {out}"
    )
    if result.failed:
        print(
            f"ftc-pin: error: {result.failed} scenario(s) failed for a reason other than "
            f"divergence; see the 'error' column of {out / 'results.csv'}",
            file=sys.stderr,
        )
        return 1
    return 0


def _substeps(text: str) -> int:
    from .plant.engine import MAX_SUBSTEPS

    n = positive_int(text)
    if n > MAX_SUBSTEPS:
        raise argparse.ArgumentTypeError(
            f"{n}: expected at most {MAX_SUBSTEPS} plant steps per control period"
        )
    return n


def _fps(text: str) -> float:
    x = positive_float(text)
    if x > 240:
        raise argparse.ArgumentTypeError(f"{text}: expected at most 240 frames per second")
    return x


def _report_parser() -> argparse.ArgumentParser:
    """The usage of ``ftc-pin campaign report DIR`` (parsed by the ``campaign`` parser)."""
    p = argparse.ArgumentParser(
        prog="ftc-pin campaign report",
        description="Summarise a campaign folder written by 'ftc-pin campaign PLAN.toml': "
        "write summary.md and the plots into DIR, then print the summary.",
    )
    p.add_argument("dir", metavar="DIR", help="the campaign folder (the --out of the run)")
    return p


class _CampaignHelp(argparse.Action):
    """``-h``: the campaign's help, or the report's after ``campaign report``."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, **kw):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, **kw)

    def __call__(self, parser, namespace, values, option_string=None):
        if getattr(namespace, "plan", None) == "report":
            _report_parser().print_help()
        else:
            parser.print_help()
        parser.exit()


class _ReportDir(argparse.Action):
    """The second positional: only ``campaign report`` takes one."""

    def __call__(self, parser, namespace, values, option_string=None):
        plan = getattr(namespace, "plan", None)
        if values is not None and plan != "report":
            parser.error(
                f"unexpected argument {values!r} after {plan}: only "
                "'ftc-pin campaign report DIR' takes a second argument"
            )
        setattr(namespace, self.dest, values)


def _setup_logging(path: str | None) -> list[logging.Handler]:
    """Progress and notes to stderr, and to ``path`` when given; returns the handlers."""
    handlers: list[logging.Handler] = []
    fh = None
    if path:
        fh = logging.FileHandler(path, encoding="utf-8")  # OSError: reported by main()
        fh.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(asctime)s %(message)s", "%H:%M:%S"))
    # progress lines marked for files only: a progress bar is on the terminal
    handler.addFilter(lambda r: getattr(r, "ftc_pin_progress", None) != "file")
    handlers.append(handler)
    if fh is not None:
        handlers.append(fh)
    log.setLevel(logging.INFO)
    for h in handlers:
        log.addHandler(h)
    return handlers


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ftc-pin", description="Fault-tolerant control of robot manipulators on Pinocchio."
    )
    parser.add_argument("--log", default=None, help="also write progress and notes to this file")
    parser.add_argument(
        "--progress-every",
        type=positive_float,
        default=None,
        metavar="SECONDS",
        help="seconds between progress lines when not on a terminal (default: 10)",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="print a robot's joints, limits and friction")
    p.add_argument(
        "robot",
        nargs="?",
        default="two_link",
        help=f"a .urdf path or one of: {', '.join(BUNDLED_ROBOTS)} (default: two_link)",
    )
    p.add_argument("--gravity", type=float, default=None, help="gravity along -z [m/s^2]")
    p.set_defaults(func=_info)

    p = sub.add_parser(
        "reproduce",
        help="run the paper's four cases (printed and documented gains), write Table 1 and figures",
    )
    p.add_argument("--out", default="reproduction", help="output folder (default: reproduction)")
    p.add_argument(
        "--dt", type=positive_float, default=1e-4, help="control period [s] (default: 1e-4)"
    )
    p.add_argument(
        "--substeps",
        type=_substeps,
        default=1,
        help="plant steps per control period (1 to ftc_pin.plant.engine.MAX_SUBSTEPS)",
    )
    p.add_argument(
        "--workers", type=positive_int, default=None, help="processes (default: all cores)"
    )
    p.add_argument("--check-dt", action="store_true", help="also run the documented gains at dt/2")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument(
        "--doc",
        default=None,
        help="also write the Markdown page to this path (missing folders are created)",
    )
    p.set_defaults(func=_reproduce)

    p = sub.add_parser(
        "animate",
        help="simulate a faulted run and save it as a self-contained MeshCat HTML replay",
    )
    p.add_argument("--robot", choices=("two_link", "panda"), default="two_link")
    p.add_argument(
        "--case",
        type=int,
        default=None,
        choices=(1, 2, 3, 4),
        help="the paper's case, for the two-link arm only (default: 2)",
    )
    p.add_argument(
        "--gains",
        choices=("two_link_tuned", "paper"),
        default=None,
        help="gains for the two-link arm only (default: two_link_tuned)",
    )
    p.add_argument(
        "--law",
        choices=("paper", "per_joint"),
        default=None,
        help="control law (default: paper on two_link, per_joint on panda)",
    )
    p.add_argument(
        "--dt",
        type=positive_float,
        default=None,
        help="control period [s] (default: 1e-4 two_link, 1e-3 panda)",
    )
    p.add_argument(
        "--fps", type=_fps, default=30.0, help="animation frames per second (0 < fps <= 240)"
    )
    p.add_argument("--out", default="replay.html", help="the HTML file to write")
    p.add_argument(
        "--no-autoplay",
        action="store_true",
        help="the replay waits for play in MeshCat's Animations panel (default: plays and loops)",
    )
    p.add_argument(
        "--meshes",
        choices=("visual", "collision"),
        default="visual",
        help="meshes of the arm: visual (detailed) or collision (a much smaller file)",
    )
    p.add_argument("--view", action="store_true", help="also play it in a live MeshCat view")
    p.add_argument(
        "--host",
        type=listen_host,
        default=None,
        help="with --view only: the address the live viewer listens on (default: 127.0.0.1; "
        "another one makes it reachable from the network)",
    )
    p.add_argument(
        "--speed",
        type=positive_float,
        default=None,
        help="with --view only: live playback speed (default: 1)",
    )
    p.set_defaults(func=_animate, animate_parser=p)

    p = sub.add_parser(
        "campaign",
        help="run a fault campaign (TOML) locally or on a Dask cluster; "
        "'campaign report DIR' summarises one",
        description="Run a fault campaign (a TOML plan, docs/campaigns.md), validated as a "
        "whole before the first run. 'ftc-pin campaign report DIR' summarises a campaign "
        "folder instead (ftc-pin campaign report --help).",
        add_help=False,
    )
    p.add_argument("-h", "--help", action=_CampaignHelp, help="show this help message and exit")
    p.add_argument("plan", help="the campaign's TOML file, or 'report'")
    p.add_argument(
        "dir",
        nargs="?",
        default=None,
        action=_ReportDir,
        help="with 'report': the campaign folder",
    )
    p.add_argument("--out", default=None, help="output folder (default: campaign-NAME)")
    add_scheduler_arguments(p, "Dask scheduler address, tcp://host:8786")
    p.add_argument(
        "--workers", type=positive_int, default=None, help="local processes (default: all)"
    )
    p.add_argument("--keep-series", action="store_true", help="keep each run's time series")
    p.add_argument(
        "--keep-failed", action="store_true", help="do not retry rows that failed in a former run"
    )
    p.set_defaults(func=_campaign)

    from .studies.benchmark.command import add_parsers

    add_parsers(sub)  # tune, benchmark
    from .robot_command import add_parser

    add_parser(sub)  # run
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    from .studies import runner

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        handlers = _setup_logging(args.log)
    except OSError as exc:
        print(f"ftc-pin: error: --log {args.log}: {_why(exc)}", file=sys.stderr)
        return 2
    every = runner.PROGRESS_EVERY
    if args.progress_every is not None:
        runner.PROGRESS_EVERY = args.progress_every
    try:
        return int(args.func(args))
    except Interrupted as exc:
        print(f"ftc-pin: {exc}; finished runs were kept", file=sys.stderr)
        return 128 + exc.signum
    except FtcPinError as exc:
        print(f"ftc-pin: error: {exc}", file=sys.stderr)
        return 2
    finally:
        runner.PROGRESS_EVERY = every
        for h in handlers:  # main() may run again in this process (tests, notebooks)
            log.removeHandler(h)
            h.close()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
