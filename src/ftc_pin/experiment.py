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

import dataclasses
import importlib.metadata as md
import math
import platform
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .backends.base import Measurement, RobotBackend
from .control.base import Controller
from .exceptions import FaultError, GainError, ReflexError
from .faults.actuator import ActuatorFault
from .references import Reference
from .runtime.loop import ControlLoop, Monitor, drive
from .runtime.safety import SafetyLimits, Trip
from .sim.log import LogError, save_result
from .sim.loop import check_loop, fault_tuple, result_from_record, warn_late_faults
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


def _warm_up(loop: ControlLoop, reference: Reference, q: np.ndarray | None) -> None:
    """Three periods of the whole tick (numba compiles the law and the safety layer's
    kernels on their first call), on the reference's start; then everything is reset."""
    q_ref, v_ref, _ = (np.asarray(x, dtype=float) for x in reference.evaluate(0.0))
    n = loop.n
    q = np.broadcast_to(q_ref, (n,)).copy() if q is None else np.array(q, dtype=float)
    v = np.zeros(n)
    monitor, loop.monitor = loop.monitor, None  # a monitor's state is the user's: not warmed
    try:
        for k in range(3):
            loop.step(Measurement(k, k * loop.dt, q, v))
    finally:
        loop.monitor = monitor
        loop.reset()


def run(
    backend: RobotBackend,
    controller: Controller,
    reference: Reference,
    *,
    duration: float,
    faults: Sequence[ActuatorFault] | ActuatorFault = (),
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
        faults: actuator faults injected on the command path (no locks on a robot);
            one fault alone counts as a list of one.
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
    faults = fault_tuple("faults", faults)
    warn_late_faults(faults, steps * dt)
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
    if isinstance(start_tolerance, bool) or not (
        isinstance(start_tolerance, (int, float))
        and math.isfinite(start_tolerance)
        and start_tolerance >= 0
    ):
        raise GainError("start_tolerance", start_tolerance, "a finite gap >= 0 rad")
    if log is not None:
        folder = Path(log).absolute().parent
        if not folder.is_dir() or Path(log).is_dir():
            raise LogError(f"{log}: the log's folder {folder} does not exist (or it is a folder)")
    planned = getattr(backend, "steps", None)
    if planned is not None and planned != steps:
        raise GainError("duration", duration, f"the simulated robot's {planned} periods of {dt} s")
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
    _warm_up(loop, reference, now)
    address = getattr(backend, "address", backend.name)
    rec = drive(
        backend,
        loop,
        progress=progress,
        desc=f"run {backend.name}",
        freeze_gc=freeze_gc,
        keep_errors=True,
    )
    reflexes = backend.reflexes(rec.error) if rec.error is not None else None
    if rec.error is not None and rec.rows == 0:
        if reflexes is not None:
            raise ReflexError(address, 0.0, 0, reflexes, str(rec.error)[:300]) from rec.error
        raise rec.error
    if reflexes is not None:  # the robot ended the motion: a trip of the robot's own
        k = rec.rows - 1
        trip = Trip(k * dt, k, "robot_reflex", "", float("nan"), float("nan"), ", ".join(reflexes))
        trips = (*rec.safety.trips, trip)
        rec.safety = dataclasses.replace(rec.safety, trips=trips, stopped=True)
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
        try:
            saved = str(save_result(result, log))
        except LogError as exc:  # never lose the run, nor hide why it ended
            warnings.warn(f"the run was not saved: {exc}", UserWarning, stacklevel=2)
    if rec.error is not None:
        if reflexes is not None:
            trip = rec.safety.trips[-1]
            raise ReflexError(
                address, trip.t, trip.k, reflexes, str(rec.error)[:300], saved
            ) from rec.error
        if saved and hasattr(rec.error, "add_note"):
            rec.error.add_note(f"ftc_pin: the run so far is in {saved}")
        raise rec.error
    return result
