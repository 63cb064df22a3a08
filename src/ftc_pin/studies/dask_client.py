"""Connecting to a Dask scheduler: the address checked, the handshake bounded in time.

:class:`~ftc_pin.studies.runner.Runner` uses :func:`connect` for ``--scheduler``;
an address that is not a Dask scheduler's is a clear error within the timeout.
"""

from __future__ import annotations

import threading
from typing import Any

from ..exceptions import ArgumentError, FtcPinError

__all__ = ["CONNECT_SLACK", "check_address", "connect"]


#: seconds past ``scheduler_timeout`` that :func:`connect` waits for the client itself
CONNECT_SLACK = 1.0


def check_address(scheduler: object) -> str:
    """``scheduler`` if distributed can parse it as an address, else :class:`ArgumentError`."""
    from distributed.comm import get_address_host_port, parse_address
    from distributed.comm.registry import get_backend

    expected = "a Dask scheduler address such as tcp://host:8786"
    if not isinstance(scheduler, str) or "://" not in scheduler:
        raise ArgumentError("scheduler", scheduler, expected)
    try:
        scheme, _ = parse_address(scheduler)
        get_backend(scheme)
        if scheme in ("tcp", "tls", "ws", "wss"):
            get_address_host_port(scheduler)
    except ValueError as exc:  # "missing port number", "unknown address scheme"
        raise ArgumentError("scheduler", scheduler, f"{expected} ({exc})") from None
    return scheduler


def connect(scheduler: str, timeout: float):
    """A ``distributed.Client`` of ``scheduler``, or an :class:`FtcPinError` within the timeout.

    The client is made in a thread and waited for at most ``timeout`` +
    :data:`CONNECT_SLACK` seconds of wall-clock time: a server that accepts the
    connection and never answers as a scheduler (an HTTP server) would hold
    distributed's handshake for much longer than its own ``timeout``. Anything
    that is not a scheduler's answer (distributed reads a garbage frame length,
    a protocol error) is reported as "not a Dask scheduler".
    """
    from dask.distributed import Client

    check_address(scheduler)
    lock = threading.Lock()
    box: dict[str, Any] = {}

    def connect() -> None:
        try:
            client = Client(scheduler, timeout=timeout)
        except BaseException as exc:
            box["error"] = exc
            return
        with lock:
            if box.get("gave_up"):
                client.close()
            else:
                box["client"] = client

    th = threading.Thread(target=connect, name="ftc_pin dask connect", daemon=True)
    th.start()
    try:
        th.join(timeout + CONNECT_SLACK)
    finally:
        with lock:
            if "client" not in box:
                box["gave_up"] = True
    if "client" in box:
        return box["client"]
    exc = box.get("error")
    hint = "is it running, and is the address right?"
    if exc is None:
        raise FtcPinError(
            f"cannot reach the Dask scheduler at {scheduler} within {timeout:g} s: no scheduler "
            f"answered (something accepts connections there but does not speak Dask); {hint}"
        )
    if isinstance(exc, (OSError, TimeoutError)):  # distributed: "Timed out trying to connect"
        raise FtcPinError(
            f"cannot reach the Dask scheduler at {scheduler} within {timeout:g} s "
            f"({type(exc).__name__}: {exc}); {hint}"
        ) from None
    what = f"{type(exc).__name__}: {exc}"
    if len(what) > 200:
        what = what[:197] + "..."
    raise FtcPinError(
        f"{scheduler}: not a Dask scheduler ({what}); is the address that of a Dask scheduler?"
    ) from None
