"""Value types of the ``ftc-pin`` arguments and checks of output paths, for every subcommand."""

from __future__ import annotations

import argparse
from pathlib import Path

from .exceptions import FtcPinError

__all__ = [
    "add_scheduler_arguments",
    "check_out_dir",
    "check_out_file",
    "listen_host",
    "out_dir",
    "positive_float",
    "positive_int",
    "scheduler_options",
    "seed",
    "why",
]


def positive_int(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"{n}: expected an integer >= 1")
    return n


def seed(text: str) -> int:
    """A random seed: a whole number in [0, 2**32 - 1] (what numpy and Optuna accept)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if not 0 <= n < 2**32:
        raise argparse.ArgumentTypeError(f"{n}: expected a seed in [0, 2**32 - 1]")
    return n


def positive_float(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (x > 0 and x < float("inf")):
        raise argparse.ArgumentTypeError(f"{text}: expected a finite number > 0")
    return x


def listen_host(text: str) -> str:
    """An address this machine can listen on (``--host``), checked before any work."""
    from .meshcat_server import check_host

    try:
        return check_host(text)
    except FtcPinError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def scheduler_address(text: str) -> str:
    """``scheme://host:port``, checked before the study starts."""
    import re

    m = re.fullmatch(r"([a-z][a-z0-9+.-]*)://(\[[^\]]+\]|[^\s:/\[\]]+):(\d+)/?", text.strip())
    if m is None:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a Dask scheduler address; expected tcp://HOST:PORT"
        )
    if not 0 < int(m.group(3)) < 65536:
        raise argparse.ArgumentTypeError(f"{text!r}: port {m.group(3)} is not in 1..65535")
    return text.strip()


#: how long a study waits for a Dask scheduler to answer, unless told [s]
SCHEDULER_TIMEOUT = 10.0


def add_scheduler_arguments(p: argparse.ArgumentParser, help: str) -> None:
    """``--scheduler`` (``help``) and ``--scheduler-timeout``, the same for every study."""
    p.add_argument("--scheduler", type=scheduler_address, default=None, help=help)
    p.add_argument(
        "--scheduler-timeout",
        type=positive_float,
        default=None,
        metavar="SECONDS",
        help="with --scheduler: give up if the scheduler does not answer within this time "
        f"(default: {SCHEDULER_TIMEOUT:g})",
    )


def scheduler_options(args: argparse.Namespace) -> dict[str, object]:
    """``scheduler`` and ``scheduler_timeout`` from the parsed arguments, checked together.

    A ``--scheduler-timeout`` without ``--scheduler`` would be ignored: it is
    refused instead, with what to do.
    """
    if args.scheduler_timeout is not None and args.scheduler is None:
        raise FtcPinError(
            f"--scheduler-timeout {args.scheduler_timeout:g} without --scheduler: it bounds the "
            "wait for a Dask scheduler, and without one the runs are local; add --scheduler "
            "tcp://HOST:PORT or drop --scheduler-timeout"
        )
    timeout = SCHEDULER_TIMEOUT if args.scheduler_timeout is None else args.scheduler_timeout
    return {"scheduler": args.scheduler, "scheduler_timeout": timeout}


def out_dir(text: str) -> str:
    """A folder we can create or write into (``--out``): :func:`check_out_dir` as a type."""
    try:
        check_out_dir(text, flag="")
    except FtcPinError as exc:
        raise argparse.ArgumentTypeError(str(exc).lstrip()) from None
    return text


def why(exc: OSError) -> str:
    """What an OS error says, in a few words."""
    return exc.strerror or type(exc).__name__


def check_out_dir(out: str, flag: str = "--out") -> None:
    """Fail before any work if ``out`` cannot be a folder we write into.

    The folder may not exist yet (it is created), but its parent must.
    """
    p = Path(out)
    if p.exists():
        if not p.is_dir():
            raise FtcPinError(f"{flag} {out}: exists and is not a folder; give a folder")
        _probe_folder(p, f"{flag} {out}")
        return
    parent = p.absolute().parent
    if not parent.exists():
        raise FtcPinError(f"{flag} {out}: the folder {parent} does not exist; create it first")
    if not parent.is_dir():
        raise FtcPinError(f"{flag} {out}: {parent} is not a folder")
    _probe_folder(parent, f"{flag} {out}")


def check_out_file(
    out: str, flag: str, example: str = "replay.html", *, make_parents: bool = False
) -> None:
    """Fail before any work if ``out`` cannot be a file we (over)write.

    With ``make_parents``, missing folders above it are allowed (they are created).
    """
    p = Path(out)
    if out.endswith("/") or p.is_dir():
        raise FtcPinError(f"{flag} {out}: is a folder; give a file name such as {p / example}")
    parent = p.absolute().parent
    if make_parents:
        while not parent.exists() and parent != parent.parent:
            if parent.is_symlink():
                break
            parent = parent.parent
    if not parent.exists():
        raise FtcPinError(f"{flag} {out}: the folder {parent} does not exist; create it first")
    if not parent.is_dir():
        raise FtcPinError(f"{flag} {out}: {parent} is not a folder")
    if p.exists():
        try:
            with open(p, "r+b"):  # opens for writing without truncating
                pass
        except OSError as exc:
            raise FtcPinError(f"{flag} {out}: cannot write this file ({why(exc)})") from None
    else:
        _probe_folder(parent, f"{flag} {out}")


def _probe_folder(folder: Path, what: str) -> None:
    """Create and remove a file in ``folder``: the one sure test that we may write there."""
    import tempfile

    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".ftc-pin-probe-"):
            pass
    except OSError as exc:
        raise FtcPinError(f"{what}: cannot write in {folder} ({why(exc)})") from None
