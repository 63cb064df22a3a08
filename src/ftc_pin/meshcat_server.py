"""A MeshCat server with every port on loopback, and the window ftc_pin's viewer talks to.

meshcat 0.3.2's ``ZMQWebSocketBridge`` binds its HTTP/WebSocket port to all
interfaces; this module starts the bridge in a subprocess with that port bound
to the host it is given (127.0.0.1 unless the caller chose otherwise) and the
ZMQ port to 127.0.0.1. The server exits when its parent process is gone.
"""

from __future__ import annotations

import ipaddress
import os
import re
import select
import socket
import subprocess
import sys
import time
from pathlib import Path

from .exceptions import ArgumentError, FtcPinError

__all__: list[str] = []


#: the MeshCat server of a live viewer: meshcat's ZMQWebSocketBridge, with the
#: HTTP/WebSocket port bound to ``argv[1]`` (meshcat 0.3.2 binds it to all
#: interfaces) and the ZMQ port to 127.0.0.1; it exits when its parent is gone
_SERVER_SCRIPT = r"""
import os, sys, threading, time
from meshcat.servers import zmqserver as z

http_host, parent = sys.argv[1], int(sys.argv[2])


class Bridge(z.ZMQWebSocketBridge):
    def make_app(self):
        app = super().make_app()
        listen = app.listen

        def listen_on_host(port, **kw):
            return listen(port, address=http_host, **kw)

        app.listen = listen_on_host
        return app


def watch_parent():
    while os.getppid() == parent:
        time.sleep(0.5)
    os._exit(0)


bridge = Bridge(host="127.0.0.1")
shown = "[" + http_host + "]" if ":" in http_host else http_host
web_url = "http://%s:%d/static/" % (shown, bridge.fileserver_port)
threading.Thread(target=watch_parent, daemon=True).start()
print("zmq_url=" + bridge.zmq_url, flush=True)
print("web_url=" + web_url, flush=True)
devnull = os.open(os.devnull, os.O_WRONLY)
os.dup2(devnull, 1)  # the parent stops reading after the two lines above
try:
    bridge.run()
except KeyboardInterrupt:
    pass
"""

_LOOPBACK_NAMES = ("localhost", "localhost.localdomain", "ip6-localhost")


def _is_loopback(host: str) -> bool:
    if host.lower() in _LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def check_host(host: object, name: str = "host") -> str:
    """``host`` if this machine can listen on it, else an :class:`ArgumentError` naming it.

    An IP address or a host name that resolves, and that a socket can be bound to
    here (an address of this machine); checked in milliseconds, before the
    server is started (which would otherwise wait for its timeout).
    """
    expected = "an address of this machine to listen on, such as '127.0.0.1'"
    if not isinstance(host, str) or not host.strip():
        raise ArgumentError(name, host, expected)
    bare = host.strip().strip("[]")
    try:
        ipaddress.ip_address(bare)
    except ValueError:
        if re.fullmatch(r"[0-9.]+", bare):  # not a host name: a malformed IPv4 address
            raise ArgumentError(name, host, f"{expected}; it is not a valid IPv4 address") from None
        try:
            socket.getaddrinfo(bare, None, type=socket.SOCK_STREAM)
        except (OSError, UnicodeError) as exc:
            why = getattr(exc, "strerror", None) or str(exc)
            raise ArgumentError(name, host, f"{expected}; it does not resolve ({why})") from None
    try:
        infos = socket.getaddrinfo(bare, 0, type=socket.SOCK_STREAM)
        family, kind, proto, _, address = infos[0]
        with socket.socket(family, kind, proto) as sock:
            sock.bind(address)
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        raise ArgumentError(name, host, f"{expected}; binding to it failed ({why})") from None
    return host


def _start_server(host: str, timeout: float = 30.0) -> tuple[subprocess.Popen, str, str]:
    """Start a MeshCat server bound to ``host``; return (process, zmq_url, web_url)."""
    proc = subprocess.Popen(
        [sys.executable, "-u", "-c", _SERVER_SCRIPT, host, str(os.getpid())],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
    )
    urls: dict[str, str] = {}
    buf = b""
    fd = proc.stdout.fileno()
    deadline = time.monotonic() + timeout
    try:
        while len(urls) < 2:
            left = deadline - time.monotonic()
            if left <= 0:
                raise FtcPinError(
                    f"the MeshCat server on {host} did not start within {timeout:g} s"
                )
            ready, _, _ = select.select([fd], [], [], left)
            if not ready:
                continue
            chunk = os.read(fd, 4096)
            if not chunk:
                raise FtcPinError(
                    f"the MeshCat server on {host} exited with status {proc.wait(timeout=5)} "
                    "before it was ready (is the address one of this machine's?)"
                )
            buf += chunk
            *lines, buf = buf.split(b"\n")
            for line in lines:
                key, _, value = line.decode("utf-8", "replace").strip().partition("=")
                if key in ("zmq_url", "web_url"):
                    urls[key] = value
    except BaseException:
        _stop(proc)
        raise
    proc.stdout.close()  # nothing more is read: the server's later output is dropped
    return proc, urls["zmq_url"], urls["web_url"]


def _stop(proc: subprocess.Popen | None) -> None:
    if proc is None or proc.poll() is not None:
        return
    proc.terminate()
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:  # pragma: no cover
        proc.kill()
        proc.wait()


class _Window:
    """A MeshCat window that keeps the scene here, and forwards it to a live server if any.

    It replaces ``meshcat.visualizer.ViewerWindow``: the scene tree is recorded as
    the MeshCat server records it, so :meth:`get_scene` writes the static HTML
    without asking a server (or without one at all).
    """

    def __init__(self, zmq_url: str | None, web_url: str | None, server_proc=None) -> None:
        import zmq
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()
        self.animation: bytes | None = None
        self.zmq_url = zmq_url
        self.web_url = web_url
        self.server_proc = server_proc
        self.zmq_socket = None
        if zmq_url is not None:
            self._context = zmq.Context.instance()
            self.zmq_socket = self._context.socket(zmq.REQ)
            self.zmq_socket.connect(zmq_url)
            if web_url is None:  # an existing server: ask it (quietly) for its address
                self.zmq_socket.send(b"url")
                self.web_url = self.zmq_socket.recv().decode("utf-8")
                # as meshcat does: reconnect after asking for the URL
                self.zmq_socket.close(linger=0)
                self.zmq_socket = self._context.socket(zmq.REQ)
                self.zmq_socket.connect(zmq_url)

    def send(self, command) -> None:
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node

        data = command.lower()
        packed = umsgpack.packb(data)
        kind = data["type"]
        if self.zmq_socket is not None:
            self.zmq_socket.send_multipart([kind.encode(), data["path"].encode(), packed])
            self.zmq_socket.recv()
        path = [p for p in data["path"].split("/") if p]
        if kind == "set_animation":
            self.animation = packed
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()
                self.animation = None
        else:
            node = find_node(self.tree, path)
            if kind == "set_transform":
                node.transform = packed
            elif kind == "set_object":
                node.object = packed
                node.properties = []
            elif kind == "set_property":
                node.properties.append(packed)

    def get_scene(self) -> str:
        """The scene as one self-contained HTML page (as meshcat's ``static_html``)."""
        import base64

        import meshcat
        from meshcat.servers.tree import walk

        def create_command(data: bytes) -> str:  # as meshcat.servers.zmqserver does
            return (
                '\nfetch("data:application/octet-binary;base64,'
                + base64.b64encode(data).decode("utf-8")
                + '")\n    .then(res => res.arrayBuffer())\n'
                "    .then(buffer => viewer.handle_command_bytearray(new Uint8Array(buffer)));\n"
            )

        parts = []
        for node in walk(self.tree):
            if node.object is not None:
                parts.append(create_command(node.object))
            parts.extend(create_command(p) for p in node.properties)
            if node.transform is not None:
                parts.append(create_command(node.transform))
        if self.animation is not None:  # last: after the objects it moves
            parts.append(create_command(self.animation))
        js = (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text(
            encoding="utf-8"
        )
        return (
            "<!DOCTYPE html>\n<html>\n<head><meta charset=utf-8><title>MeshCat</title></head>\n"
            '<body>\n<div id="meshcat-pane"></div>\n<script>\n'
            + js
            + '\n</script>\n<script>\nvar viewer = new MeshCat.Viewer(document.getElementById("'
            'meshcat-pane"));\n'
            + "".join(parts)
            + "\n</script>\n<style>body {margin: 0;} #meshcat-pane {width: 100vw; "
            "height: 100vh; overflow: hidden;}</style>\n</body>\n</html>\n"
        )

    def open(self) -> None:  # pragma: no cover - needs a browser
        import webbrowser

        webbrowser.open(self.web_url, new=2)

    def close(self) -> None:
        if self.zmq_socket is not None:
            self.zmq_socket.close(linger=0)
            self.zmq_socket = None
        _stop(self.server_proc)
        self.server_proc = None
