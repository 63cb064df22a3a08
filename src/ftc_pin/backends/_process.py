"""A simulated robot's server as a child process: started, waited for, stopped, not left behind."""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from ..exceptions import RobotError

__all__ = ["ServerProcess", "free_loopback_address", "listening"]

COMMAND_PORT = 1337  # libfranka always connects here


def free_loopback_address() -> str:
    """A 127.x.y.z address whose ports 1337 (robot) and 1338 (gripper) are free."""
    import random

    rng = random.Random()
    for _ in range(200):
        host = f"127.{rng.randint(1, 254)}.{rng.randint(0, 255)}.{rng.randint(1, 254)}"
        free = True
        for port in (COMMAND_PORT, COMMAND_PORT + 1):
            with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
                try:
                    s.bind((host, port))
                except OSError:
                    free = False
                    break
        if free:
            return host
    raise RobotError("127.0.0.0/8", "no loopback address with a free port 1337 found")


def listening(pid: int, host: str, port: int = COMMAND_PORT) -> bool:
    """Whether process ``pid`` listens on ``host:port`` (TCP), without connecting to it."""
    import psutil

    try:
        conns = psutil.Process(pid).net_connections(kind="tcp")
    except psutil.Error:
        return False
    return any(
        c.status == psutil.CONN_LISTEN and c.laddr.ip == host and c.laddr.port == port
        for c in conns
    )


class ServerProcess:
    """Run ``cmd`` until it prints ``READY`` and listens on ``address:1337``; stop it on exit.

    Its output goes to a log file (:attr:`log_path`) while it runs, never to a pipe
    that could fill up and block it; :meth:`stop` keeps that output in
    :attr:`output` and removes the file, so no run leaves a file behind.
    """

    def __init__(
        self,
        cmd: Sequence[str],
        address: str,
        *,
        env: dict[str, str] | None = None,
        startup: float = 120.0,
        what: str = "the simulated robot",
    ) -> None:
        self.cmd, self.address, self.startup, self.what = list(cmd), address, startup, what
        self.env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
        self.process: subprocess.Popen | None = None
        self.log_path: Path | None = None
        #: the server's output (stdout and stderr) of its last run, once stopped
        self.output = ""

    def start(self) -> ServerProcess:
        fd, name = tempfile.mkstemp(prefix="ftc_pin-robot-", suffix=".log")
        self.log_path = Path(name)
        try:
            with os.fdopen(fd, "w") as log:
                self.process = subprocess.Popen(
                    self.cmd, stdout=log, stderr=subprocess.STDOUT, text=True, env=self.env
                )
        except BaseException:
            self.log_path = None
            with contextlib.suppress(OSError):
                os.unlink(name)
            raise
        deadline = time.monotonic() + self.startup
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                break
            text = self.log_path.read_text(errors="replace")
            if "READY" in text and listening(self.process.pid, self.address):
                return self
            time.sleep(0.1)
        tail = self.log_path.read_text(errors="replace").strip().splitlines()[-5:]
        self.stop()
        raise RobotError(self.address, f"{self.what} did not start: " + " | ".join(tail))

    def stop(self) -> None:
        """Terminate the server and wait for it (killed after 10 s); keep its output in
        :attr:`output` and remove its log file; idempotent."""
        p = self.process
        if p is None:
            return
        try:
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(10)
        finally:
            self.process = None
            log, self.log_path = self.log_path, None
            if log is not None:
                with contextlib.suppress(OSError):
                    self.output = log.read_text(errors="replace")
                with contextlib.suppress(OSError):
                    log.unlink()
