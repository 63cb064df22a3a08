"""The live viewer listens on loopback only; another address needs an explicit argument."""

from __future__ import annotations

import ipaddress
import subprocess
import sys
import time

import psutil
import pytest

from ftc_pin import FtcPinError
from ftc_pin import viewer as viewer_module
from ftc_pin.viewer import FaultViewer


def _listening(pid: int) -> list[tuple[str, int]]:
    """(address, port) of every listening TCP socket of the process ``pid``."""
    conns = psutil.Process(pid).net_connections(kind="tcp")
    return [(c.laddr.ip, c.laddr.port) for c in conns if c.status == psutil.CONN_LISTEN]


def _kill(pid: int | None) -> None:
    if pid is None:
        return
    try:
        p = psutil.Process(pid)
        p.kill()
        p.wait(timeout=5)
    except psutil.Error:
        pass


def test_every_port_of_the_live_viewer_is_on_loopback(two_link):
    pid = None
    try:
        with FaultViewer(two_link) as viewer:
            pid = viewer.server_pid
            assert pid is not None
            listening = _listening(pid)
            # the ZMQ port and the HTTP/WebSocket port the browser uses
            assert len(listening) >= 2, listening
            assert all(ipaddress.ip_address(ip).is_loopback for ip, _ in listening), listening
            ports = {port for _, port in listening}
            assert int(viewer.url.rsplit(":", 1)[1].split("/")[0]) in ports
            assert viewer.url.startswith("http://127.0.0.1:")
        assert _gone(pid, 5.0), "close() ends the server it started"
    finally:
        _kill(pid)


def _gone(pid: int, within: float) -> bool:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        try:
            if psutil.Process(pid).status() == psutil.STATUS_ZOMBIE:
                return True
        except psutil.NoSuchProcess:
            return True
        time.sleep(0.1)
    return False


def test_the_server_ends_with_the_process_that_started_it(tmp_path):
    code = (
        "import time\n"
        "from ftc_pin import load_robot\n"
        "from ftc_pin.viewer import FaultViewer\n"
        "v = FaultViewer(load_robot('two_link'))\n"
        "print(v.server_pid, flush=True)\n"
        "time.sleep(60)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    pid = None
    try:
        pid = int(proc.stdout.readline())
        assert _listening(pid)
        proc.kill()  # no clean-up runs in the parent
        proc.wait(timeout=10)
        assert _gone(pid, 5.0), "the MeshCat server outlived its parent"
    finally:
        proc.kill()
        proc.wait(timeout=10)
        _kill(pid)


def test_another_host_needs_an_explicit_argument_and_warns(two_link, monkeypatch):
    seen = []

    def fake_start(host, timeout=30.0):  # record the address, start nothing
        seen.append(host)
        raise FtcPinError("not started in this test")

    monkeypatch.setattr(viewer_module, "_start_server", fake_start)
    with pytest.raises(FtcPinError, match="not started"):
        FaultViewer(two_link)
    with pytest.raises(FtcPinError, match="not started"):
        FaultViewer(two_link, host="localhost")
    with pytest.warns(UserWarning, match="reachable from the network"):
        with pytest.raises(FtcPinError, match="not started"):
            FaultViewer(two_link, host="0.0.0.0")
    assert seen == ["127.0.0.1", "localhost", "0.0.0.0"]
    with pytest.raises(FtcPinError, match="host = ''"):
        FaultViewer(two_link, host="")


def test_an_offline_viewer_opens_no_port(two_link, tmp_path):
    me = psutil.Process()
    before = {c.pid for c in me.children(recursive=True)}
    with FaultViewer(two_link, live=False) as viewer:
        assert viewer.server_pid is None
        assert {c.pid for c in me.children(recursive=True)} == before
        with pytest.raises(FtcPinError, match="not live"):
            _ = viewer.url
        viewer.display(two_link.neutral())
