"""A simulated Franka that speaks libfranka's network protocol, on loopback (franky-sim).

``franky-sim`` (``pip install 'ftc_pin[franka]'``) serves a MuJoCo FR3 on the
robot's own ports (TCP 1337 for commands, UDP for the 1 kHz state and command
stream), so :class:`~ftc_pin.backends.franka.FrankaRobot` talks to it exactly
as to a robot, through ``pylibfranka``. libfranka always connects to port
1337, so each server takes its own loopback address (127.x.y.z).

This module runs such a server as a child process::

    python -m ftc_pin.backends.franky_sim --host 127.0.0.2            # until Ctrl+C

    with FrankySim() as sim:          # a free loopback address, stopped on exit
        robot = FrankaRobot(sim.address, model)

Two changes to franky-sim's own server loop, both for testing on a loaded machine:

- **lockstep**: while a motion runs, the simulation steps one period only
  after the client's command for the last state arrived (or after
  ``--timeout`` seconds), so a slow machine slows the robot down instead of
  dropping commands; without ``--realtime`` it runs as fast as the client.
  A real robot does not wait: the latency figures of ``docs/performance.md``
  measure the tick itself;
- **loopback only**: franky-sim 1.0.4 binds its UDP socket to 0.0.0.0; this
  server binds it to its own loopback address (``tests/test_franka.py`` checks
  that the process listens nowhere else).
"""

from __future__ import annotations

import argparse
import ipaddress
import signal
import socket
import sys
import time
from pathlib import Path

from ..exceptions import RobotError
from ._process import ServerProcess, free_loopback_address

__all__ = [
    "FrankySim",
    "free_loopback_address",
    "franky_sim_mjcf_joints",
    "franky_sim_model",
    "franky_sim_urdf",
    "main",
    "serve",
]


def franky_sim_urdf() -> Path:
    """The URDF of the FR3 that franky-sim simulates (and serves over the protocol)."""
    try:
        import franky_sim.urdf
    except ImportError as exc:  # pragma: no cover - depends on the extra
        raise RobotError(
            "-", f"franky-sim is not installed ({exc}): pip install 'ftc_pin[franka]'"
        ) from None
    return Path(franky_sim.urdf.URDF_PATH)


def franky_sim_mjcf_joints() -> dict[str, dict[str, float]]:
    """The arm joints' rotor inertia, damping and friction loss in franky-sim's MJCF.

    Keys are the URDF's joint names (``joint1`` ... ``joint7``); values
    ``{"armature": kg m^2, "damping": N m s/rad, "frictionloss": N m}``, read
    with MuJoCo from the ``fr3.xml`` that the simulated robot runs.
    """
    import mujoco

    assets = franky_sim_urdf().parent
    text = (assets / "fr3.xml").read_text()
    text = text.replace('meshdir="assets"', f'meshdir="{assets / "meshes"}"')
    m = mujoco.MjModel.from_xml_string(text)
    out = {}
    for i in range(1, 8):
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"fr3_joint{i}")
        dof = m.jnt_dofadr[jid]
        out[f"joint{i}"] = {
            "armature": float(m.dof_armature[dof]),
            "damping": float(m.dof_damping[dof]),
            "frictionloss": float(m.dof_frictionloss[dof]),
        }
    return out


def franky_sim_model(*, armature: bool = True):
    """The controller's model of the simulated FR3: its URDF, and the MJCF's rotor inertia.

    Pinocchio reads no rotor inertia from a URDF; the MJCF the simulation runs
    carries 0.195 kg m^2 on joints 1-4 and 0.074 on joints 5-7, up to 700 times
    the wrist links' own inertia. A model without it (``armature=False``)
    mistakes the rotors for a disturbance. Friction stays the URDF's: the
    MJCF's damping and friction loss are the mismatch a controller must bear.
    """
    from ..robot.loading import load_robot

    arm = {k: v["armature"] for k, v in franky_sim_mjcf_joints().items()} if armature else None
    return load_robot(str(franky_sim_urdf()), armature=arm)


def _loopback(host: str) -> str:
    try:
        ip = ipaddress.ip_address(host)
    except ValueError:
        raise RobotError(host, "the simulated robot takes a numeric loopback address") from None
    if not ip.is_loopback:
        raise RobotError(host, "the simulated robot listens on loopback addresses (127.x.y.z) only")
    return host


def serve(host: str, *, realtime: bool = False, timeout: float = 0.5, ready=None) -> None:
    """Run the server on ``host`` until SIGTERM or SIGINT (the module docstring)."""
    import numpy as np  # noqa: F401  (franky-sim imports it; fail here with a clear error)

    try:
        from franky_sim.franka_robot_server import FrankaRobotServer
        from franky_sim.franka_server import NonBlockingReceiver
        from franky_sim.mujoco_simulator import MujocoSimulator
    except ImportError as exc:  # pragma: no cover - depends on the extra
        raise RobotError(
            host, f"franky-sim is not installed ({exc}): pip install 'ftc_pin[franka]'"
        ) from None
    _loopback(host)

    class LoopbackServer(FrankaRobotServer):
        """franky-sim's robot server, counting commands, its UDP socket on loopback."""

        commands = 0

        def _handle_udp_command(self, command_data: bytes) -> None:
            self.commands += 1
            super()._handle_udp_command(command_data)

        def _setup_udp_connection(self, network_udp_port: int) -> None:
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.bind((host, 0))
            sock.setblocking(False)
            self._FrankaServer__client_udp_port = network_udp_port
            self._FrankaServer__udp_socket = sock
            self._FrankaServer__udp_receiver = NonBlockingReceiver(sock)
            self._FrankaServer__message_id = 0

    running = True

    def _stop(signum, frame):  # noqa: ARG001
        nonlocal running
        running = False

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    with MujocoSimulator(enable_visualization=False) as sim:
        robot = sim.add_robot()
        server = LoopbackServer(robot, [host])
        server.init()
        sim.start()
        if ready is not None:
            ready(host)
        motion, sent = 0, 0  # the current motion, and the states sent during it
        try:
            while running:
                start = time.perf_counter()
                seen = server.commands
                server.process_commands()
                if server.current_motion_id != motion:
                    motion, sent = server.current_motion_id, 0
                if motion and sent and server.udp_connected:
                    deadline = start + timeout
                    while server.commands == seen and running and time.perf_counter() < deadline:
                        time.sleep(2e-5)
                        server.process_commands()
                sim.step()
                server.send_state()
                sent += 1
                if realtime or not server.current_motion_id:
                    time.sleep(max(0.0, 1e-3 - (time.perf_counter() - start)))
        finally:
            server.cleanup()


class FrankySim(ServerProcess):
    """A franky-sim server in a child process on a loopback address (a context manager).

    Args:
        host: the address (default: a free 127.x.y.z).
        realtime: pace the simulation at 1 kHz of wall time.
        timeout: lockstep's wait for a command [s] before stepping anyway.
        startup: how long to wait for the server to be ready [s].

    Attributes:
        address: where to connect; process: the child process; log_path: its output
        file while it runs; output: its output, once stopped (the file is removed).
    """

    def __init__(
        self,
        host: str | None = None,
        *,
        realtime: bool = False,
        timeout: float = 0.5,
        startup: float = 60.0,
    ) -> None:
        address = _loopback(host) if host else free_loopback_address()
        cmd = [
            sys.executable,
            "-m",
            "ftc_pin.backends.franky_sim",
            "--host",
            address,
            "--timeout",
            str(float(timeout)),
        ]
        if realtime:
            cmd.append("--realtime")
        super().__init__(cmd, address, startup=startup, what="franky-sim")

    def __enter__(self) -> FrankySim:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m ftc_pin.backends.franky_sim",
        description="A simulated Franka (franky-sim, MuJoCo FR3) on loopback, in lockstep.",
    )
    parser.add_argument("--host", default=None, help="a 127.x.y.z address (default: a free one)")
    parser.add_argument("--realtime", action="store_true", help="pace at 1 kHz of wall time")
    parser.add_argument(
        "--timeout",
        type=float,
        default=0.5,
        help="lockstep: step anyway after this many seconds without a command",
    )
    args = parser.parse_args(argv)
    host = args.host or free_loopback_address()

    def ready(h: str) -> None:
        print(f"READY {h}", flush=True)

    try:
        serve(host, realtime=args.realtime, timeout=args.timeout, ready=ready)
    except RobotError as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
