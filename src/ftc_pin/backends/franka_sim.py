"""franka-sim: a simulated Franka that enforces the robot's reflexes, in its own environment.

``franka-sim`` (1.1.7, Apache-2.0) serves a MuJoCo FR3 behind libfranka's
protocol and, with ``enforce_motion_limits``, aborts a motion with the FCI's
own errors (``controller_torque_discontinuity`` past 1000 N m/s on ``tau_J_d``,
``tau_j_range_violation``, joint velocity limits), which pylibfranka raises as
on a robot. It pins numpy 1.26 and mujoco < 3.3, so it cannot share ftc_pin's
environment: :func:`franka_sim_python` makes a virtual environment of its own
(once, cached in ``$FTC_PIN_CACHE`` or ``~/.cache/ftc_pin``) and
:class:`FrankaSim` starts the server from it, like a database server.

Offline, franka-sim needs ``$FR3_MJCF``, an MJCF of the arm. This module gives
it franky-sim's ``fr3.xml`` (MuJoCo Menagerie's FR3 with the hand, with joint
damping, armature and friction loss), with its mesh folder made absolute. With
it, a healthy controller runs cleanly (``tests/test_franka_reflexes.py``).

The server binds one loopback address; franka-sim's UDP state socket, which it
leaves for the kernel to bind to 0.0.0.0, is bound to that address too
(:mod:`ftc_pin.backends._franka_sim_server`).
"""

from __future__ import annotations

import os
import subprocess
import sys
import venv
from pathlib import Path

from .._atomic import write_text
from ..exceptions import RobotError
from ._process import ServerProcess, free_loopback_address

__all__ = ["FRANKA_SIM_VERSION", "FrankaSim", "franka_sim_mjcf", "franka_sim_python"]

#: the franka-sim release the tests run against
FRANKA_SIM_VERSION = "1.1.7"


def _cache() -> Path:
    root = os.environ.get("FTC_PIN_CACHE") or Path.home() / ".cache" / "ftc_pin"
    return Path(root)


def franka_sim_python(version: str = FRANKA_SIM_VERSION, *, quiet: bool = True) -> Path:
    """The Python of a virtual environment holding ``franka-sim==version`` (made once).

    Raises:
        RobotError: the environment could not be made (the message has pip's last lines).
    """
    root = _cache() / f"franka-sim-{version}-py{sys.version_info.major}{sys.version_info.minor}"
    python = root / "bin" / "python"
    marker = root / ".ftc_pin-ready"
    if marker.is_file() and python.is_file():
        return python
    root.parent.mkdir(parents=True, exist_ok=True)
    venv.create(root, with_pip=True, clear=True)
    cmd = [
        str(python),
        "-m",
        "pip",
        "install",
        "--disable-pip-version-check",
        f"franka-sim=={version}",
    ]
    if quiet:
        cmd.insert(4, "-q")
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        tail = " | ".join((done.stdout + done.stderr).strip().splitlines()[-4:])
        raise RobotError("-", f"cannot install franka-sim=={version} in {root}: {tail}")
    marker.write_text(version)
    return python


def franka_sim_mjcf() -> Path:
    """franky-sim's FR3 MJCF with absolute mesh paths, written to the cache (for ``$FR3_MJCF``)."""
    from .franky_sim import franky_sim_urdf

    assets = franky_sim_urdf().parent
    out = _cache() / "fr3-mjcf" / "fr3.xml"
    out.parent.mkdir(parents=True, exist_ok=True)
    text = (assets / "fr3.xml").read_text()
    text = text.replace('meshdir="assets"', f'meshdir="{assets / "meshes"}"')
    if not out.is_file() or out.read_text() != text:
        write_text(out, text)  # another process may be reading it
    return out


class FrankaSim(ServerProcess):
    """A franka-sim server on a loopback address, reflexes enforced (a context manager).

    Args:
        host: the address (default: a free 127.x.y.z).
        enforce: abort motions that break the FCI's limits (the robot's reflexes).
        startup: how long to wait for the server [s] (the environment is made first).
    """

    def __init__(self, host: str | None = None, *, enforce: bool = True, startup: float = 120.0):
        address = host or free_loopback_address()
        if not address.startswith("127."):
            raise RobotError(address, "the simulated robot listens on loopback addresses only")
        python = franka_sim_python()
        script = Path(__file__).with_name("_franka_sim_server.py")
        cmd = [str(python), "-I", str(script), address]  # -I: not this folder on sys.path
        if not enforce:
            cmd.append("--no-enforce")
        env = {"FR3_MJCF": str(franka_sim_mjcf())}
        super().__init__(cmd, address, env=env, startup=startup, what="franka-sim")

    def __enter__(self) -> FrankaSim:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
