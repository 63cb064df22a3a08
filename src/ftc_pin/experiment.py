"""Run a controller on a robot: the same loop as :func:`ftc_pin.simulate`, on any backend.

::

    from ftc_pin import AdaptiveDSMC, LossOfEffectiveness, Step, load_robot, run
    from ftc_pin.active import ObserverCompensated
    from ftc_pin.backends.franka import FrankaRobot

    panda = load_robot("panda")
    robot = FrankaRobot("172.16.0.2", panda)
    ...
    result = run(robot, controller, reference, duration=6.0,
                 faults=[LossOfEffectiveness("panda_joint4", schedule=Step(2.0), factor=0.5)],
                 log="run.parquet")

The safety layer acts by default (:class:`~ftc_pin.runtime.safety.SafetyLimits`):
a trip stops the robot and ends the run, and the result says why. A reflex of
the robot raises :class:`~ftc_pin.exceptions.ReflexError` after the run so far
is saved to ``log``.
"""

from __future__ import annotations

import importlib.metadata as md
import platform
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .backends.base import RobotBackend
from .control.base import Controller
from .exceptions import FaultError, GainError, ReflexError, RobotError
from .faults.actuator import ActuatorFault
from .references import Reference
from .runtime.loop import ControlLoop, Monitor, drive
from .runtime.safety import SafetyLimits, Trip
from .sim.log import save_result
from .sim.loop import check_loop, result_from_record
from .sim.result import SimulationResult

__all__ = ["run", "software_versions"]


def software_versions() -> dict[str, str]:
    """The versions a log records: Python, ftc_pin and the libraries that shape a run."""
    out = {"python": platform.python_version()}
    for name in ("ftc_pin", "pin", "numpy", "numba", "mujoco", "pylibfranka", "franky-sim"):
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            pass
    return out


def _warm_up(controller: Controller, reference: Reference, periods: int = 3) -> None:
    """Call the controller a few times (numba compiles on the first call), then reset it."""
    q, v, a = (np.asarray(x, dtype=float) for x in reference.evaluate(0.0))
    n = controller.robot.nv
    q, v, a = (np.broadcast_to(x, (n,)).copy() for x in (q, v, a))
    for _ in range(periods):
        controller.update(q, v, q, v, a)
    controller.reset()


def run(
    backend: RobotBackend,
    controller: Controller,
    reference: Reference,
    *,
    duration: float,
    faults: Sequence[ActuatorFault] = (),
    safety: SafetyLimits | None = None,
    monitor: Monitor | None = None,
    log: str | Path | None = None,
    progress: bool | None = None,
    freeze_gc: bool = True,
    start_tolerance: float = 0.05,
) -> SimulationResult:
    """Run ``controller`` on ``backend`` for ``duration`` seconds and return the result.

    Args:
        backend: a :class:`~ftc_pin.backends.base.RobotBackend` (a
            :class:`~ftc_pin.backends.franka.FrankaRobot`, or a
            :class:`~ftc_pin.backends.simulated.SimulatedRobot`).
        controller: built with the backend's period and a model with the
            backend's joints.
        reference: what the arm tracks; it should start where the robot is
            (``backend.current_position()``).
        duration: [s], a whole number of periods.
        faults: actuator faults injected on the command path (no locks on a robot).
        safety: the safety layer (default: enforce every rule, libfranka's rate).
        monitor: called each period with the measurement and the wire command;
            its detection stops the run when ``safety.stop_on_fault``.
        log: save the run here (Parquet), also when it ends early.
        progress: show a progress bar (None: only on a terminal).
        freeze_gc: freeze and disable the garbage collector during the loop.
        start_tolerance: the largest gap [rad] between the reference's start and
            where the robot is; a larger one is refused before anything is sent
            (the controller would jump to the reference).

    Raises:
        ReflexError: the robot stopped the motion with a reflex (after saving ``log``).
        RobotError: the robot could not be reached or refused a command.
        FaultError, GainError: bad inputs, before anything is sent.
    """
    if not isinstance(backend, RobotBackend):
        raise GainError("backend", backend, "a RobotBackend (FrankaRobot, SimulatedRobot, ...)")
    model = getattr(controller, "robot", None)
    if model is None:
        raise GainError("controller", controller, "a Controller (with its model, dt and update())")
    dt, steps = check_loop(model, controller, reference, backend.dt, duration)
    if tuple(backend.joint_names) != tuple(model.joint_names):
        raise FaultError(
            f"the backend's joints {tuple(backend.joint_names)} are not the controller "
            f"model's {model.joint_names}"
        )
    target = "a robot" if backend.kind == "hardware" else "the command path"
    loop = ControlLoop(
        controller,
        reference,
        steps,
        faults=tuple(faults),
        safety=SafetyLimits() if safety is None else safety,
        monitor=monitor,
        record_measured=True,
        target=target,
    )
    now = backend.current_position()
    if now is not None:
        gap = np.abs(np.asarray(reference.evaluate(0.0)[0], dtype=float) - now)
        if np.any(gap > start_tolerance):
            i = int(np.argmax(gap))
            raise FaultError(
                f"the reference starts {gap[i]:.3f} rad from where {backend.name} is on "
                f"{model.joint_names[i]} (q = {now[i]:.4f} rad; start_tolerance = "
                f"{start_tolerance} rad): start it at backend.current_position()"
            )
    _warm_up(controller, reference)
    address = getattr(backend, "address", backend.name)

    reflexes: list[str] = []

    def reflex(exc: BaseException, rows: int) -> tuple[Trip, ...]:
        last_errors = getattr(backend, "last_errors", None)
        if callable(last_errors):
            reflexes.extend(last_errors())
        detail = ", ".join(reflexes) or str(exc).splitlines()[0][:200]
        k = max(rows - 1, 0)
        return (Trip(k * dt, k, "robot_reflex", "", float("nan"), float("nan"), detail),)

    rec = drive(
        backend,
        loop,
        progress=progress,
        desc=f"run {backend.name}",
        freeze_gc=freeze_gc,
        on_error=reflex if backend.kind == "hardware" else None,
    )
    if rec.rows == 0:
        raise RobotError(address, f"no period ran: {rec.error}")
    meta = {
        "source": backend.name,
        "backend": backend.describe(),
        "controller": repr(controller),
        "faults": [repr(f) for f in faults],
        "model": {"name": model.name, "urdf": str(model.urdf_path or "")},
        "versions": software_versions(),
        "duration": float(duration),
        "periods_run": rec.rows,
    }
    if "gravity" in meta["backend"]:
        meta["gravity"] = meta["backend"]["gravity"]
    result = result_from_record(
        rec,
        model,
        controller,
        reference,
        dt,
        tuple(faults),
        engine=backend.name,
        meta=meta,
    )
    saved = None
    if log is not None:
        saved = str(save_result(result, log))
    if rec.error is not None:
        trip = rec.safety.trips[-1] if rec.safety.trips else None
        if trip is not None and trip.rule == "robot_reflex":
            raise ReflexError(
                address, trip.t, trip.k, tuple(reflexes), str(rec.error)[:300], saved
            ) from rec.error
        raise RobotError(address, str(rec.error)) from rec.error
    return result
