"""Atomic file writes: a file is either whole or untouched.

A study's rows, trials and plans are written while a signal may land at any
instruction (the runner turns SIGINT and SIGTERM into an exception in the main
process). :func:`replacing` writes to a temporary beside the target and renames it
over the target only when the writer is done; if anything is raised before (an
error, the stop by a signal), the temporary is removed and the target keeps what
it had. A process killed outright (SIGKILL, or a pool worker that the runner
terminates mid-write) runs no clean-up: its hidden ``.NAME.XXXX.tmp`` stays, never
read as a result (no loader matches ``*.tmp``), and :func:`sweep` removes such
leftovers from a folder that one process owns.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["replacing", "sweep", "write_bytes", "write_text"]


@contextlib.contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path to write; on success it replaces ``path`` (mode 0644).

    The temporary is a hidden file beside ``path`` (``.NAME.XXXX.tmp``), so the
    rename never crosses file systems. On any exception, the stop by a signal
    included, it is removed and the exception goes on.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp: Path | None = None
    try:
        fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        tmp = Path(name)
        os.close(fd)
        yield tmp
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if tmp is not None:
            with contextlib.suppress(OSError):
                tmp.unlink()
        raise


def sweep(folder: str | Path) -> int:
    """Remove the temporaries that killed writers left in ``folder``; return how many.

    Only for a folder no other process is writing to at the time (a campaign's
    rows when it starts): another writer's temporary would go with them.
    """
    n = 0
    for p in Path(folder).glob(".*.tmp"):
        with contextlib.suppress(OSError):
            p.unlink()
            n += 1
    return n


def write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with replacing(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with replacing(path) as tmp:
        tmp.write_bytes(data)
