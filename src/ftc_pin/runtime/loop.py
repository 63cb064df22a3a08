"""One control loop, one tick: what a simulated robot and a real one both drive.

Per period k, :meth:`ControlLoop.step` takes the robot's
:class:`~ftc_pin.backends.base.Measurement` and returns the wire command, in
this order:

1. the reference: q_d, q_d', q_d'' at t_k = k dt (sampled once for the run);
2. the controller (and its observer, for an
   :class:`~ftc_pin.active.ObserverCompensated` controller), on the *measured* state;
3. software fault injection on the command path (:mod:`ftc_pin.runtime.injection`);
4. the torque the robot adds itself is taken off (a Franka's gravity);
5. the safety layer (:mod:`ftc_pin.runtime.safety`), when it acts online;
6. the recorder appends the period's row.

Inputs are checked once, when the loop is built (a record too large for memory
is refused before it is allocated, :mod:`ftc_pin.runtime.budget`); the tick
itself only checks what the controller returned (its size, and that it is finite).

:func:`drive` runs a loop against a backend for a number of periods and returns
the :class:`Record`; :func:`ftc_pin.simulate` and :func:`ftc_pin.run` build a
:class:`~ftc_pin.SimulationResult` from it.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from tqdm.auto import tqdm

from .._guards import below
from ..backends.base import Measurement, RobotBackend
from ..control.base import Controller
from ..exceptions import DimensionError, DivergenceError, FaultError
from ..faults.actuator import ActuatorFault
from ..references import Reference
from ..robot.model import Robot
from .audit import audit
from .budget import check_record_size, record_columns
from .injection import CommandFaults
from .safety import SafetyLayer, SafetyLimits, SafetyReport, Trip, _first_of_each
from .timing import TickTiming

__all__ = ["ControlLoop", "Record", "drive"]

#: a monitor sees each period's measured state and command and returns
#: (joint index, description) when it detects a fault, else None
Monitor = Callable[[Measurement, np.ndarray], "tuple[int, str] | None"]


@dataclass
class Record:
    """What a driven loop recorded (the runner turns it into a result).

    Attributes:
        rows: the periods recorded (``steps + 1`` unless stopped early).
        arrays: the loop's signals by result field (``tau_cmd``, ``q_meas``, ...).
        backend: the backend's signals by result field.
        states: the controller's states by name.
        safety: the safety layer's report; timing: the tick's timing.
        error: the exception that ended the run early, if any.
    """

    rows: int
    arrays: dict[str, np.ndarray]
    backend: dict[str, np.ndarray]
    states: dict[str, np.ndarray]
    safety: SafetyReport
    timing: TickTiming
    error: BaseException | None = field(default=None, repr=False)


class ControlLoop:
    """The tick of the module docstring, for ``steps`` periods of ``dt``.

    Args:
        controller: a :class:`~ftc_pin.Controller` built with the loop's period.
        reference: what the arm tracks; sampled at k dt for k = 0..steps.
        steps: the periods in the run (the loop records steps + 1 rows).
        robot: the arm's model (joint names and limits; default ``controller.robot``).
        faults: actuator faults injected on the command path (no locks).
        safety: the safety layer's limits; ``mode="record"`` leaves every
            command untouched and the trips are computed from the record at the
            end (:func:`ftc_pin.runtime.audit.audit`), at no cost to the tick.
        monitor: called with each period's measurement and wire command; a
            detection it returns stops the run when ``safety.stop_on_fault``.
        record_measured: record q_meas, v_meas (False when they are the true state).
        target: where the commands go, for error messages ("a robot").
    """

    def __init__(
        self,
        controller: Controller,
        reference: Reference,
        steps: int,
        *,
        robot: Robot | None = None,
        faults: Sequence[ActuatorFault] = (),
        safety: SafetyLimits | None = None,
        monitor: Monitor | None = None,
        record_measured: bool = True,
        target: str = "the command path",
    ) -> None:
        robot = controller.robot if robot is None else robot
        self.controller, self.reference, self.robot = controller, reference, robot
        self.dt = float(controller.dt)
        self.steps = int(steps)
        n = robot.nv
        self.n = n
        self._layout = controller.state_layout() if hasattr(controller, "state_layout") else ()
        self._width = sum(int(np.prod(shape)) for _, shape in self._layout)
        check_record_size(self.steps, record_columns(n, self._width), name="steps")
        N1 = self.steps + 1
        t = np.arange(N1) * self.dt
        self.t = t
        self._QR, self._VR, self._AR = (
            np.ascontiguousarray(np.broadcast_to(x, (N1, n))) for x in reference.sample(t)
        )
        if not (
            np.isfinite(self._QR).all()
            and np.isfinite(self._VR).all()
            and np.isfinite(self._AR).all()
        ):
            raise FaultError("the reference is not finite over the run")
        self.injection = CommandFaults(robot, faults, target)
        self.safety = SafetyLayer(robot, self.dt, safety)
        self._online = self.safety.limits.mode == "enforce"
        self.monitor = monitor
        self._record_measured = record_measured
        self._TC = np.empty((N1, n))
        self._TW = np.empty((N1, n))
        self._FA = np.zeros((N1, n), dtype=bool)
        self._QM = np.empty((N1, n))
        self._VM = np.empty((N1, n))
        self._TJ = np.full((N1, n), np.nan)
        self._TR = np.zeros((N1, n))
        self._CS = np.empty((N1, self._width))
        self._TICK = np.zeros(N1)
        self._wire_is_cmd = not (self.injection or self._online)
        self._label = type(controller).__name__
        # the unchecked path (inputs are checked at the edge); a duck-typed controller: update
        self._compute = getattr(controller, "compute", None) or controller.update
        self.reset()

    def reset(self, initial_command: np.ndarray | None = None) -> None:
        """Before a run: the controller, the injection and the safety layer start over."""
        self.controller.reset()
        self.injection.reset()
        self.safety.reset(initial_command)
        self._FA[:] = False
        self._has_tau_J = False
        self._offset = False
        self.tripped: Trip | None = None

    def step(self, m: Measurement) -> np.ndarray:
        """The wire command for period ``m.k`` (see the module docstring)."""
        t0 = time.perf_counter()
        k = m.k
        ctrl = self.controller
        if self._width:
            ctrl.state_vector(self._CS[k])
        tau = self._compute(m.q, m.v, self._QR[k], self._VR[k], self._AR[k])
        if not (isinstance(tau, np.ndarray) and tau.shape == (self.n,)):
            raise DimensionError(
                f"the torque returned by {self._label}.update", np.shape(tau), (self.n,)
            )
        if not (below(tau, 1e24) if tau.dtype == _F8 else tau @ tau < 1e24):  # NaN: False
            if not self._online:
                names = self.robot.joint_names
                raise DivergenceError.first(names, k, self.t[k], "tau_cmd", tau, 1e12)
            # on a robot the layer stops the run; the last safe command is what leaves
            safe = self.safety.reject(k, m.t, tau)
            self._TC[k] = safe
            self._TW[k] = safe
            self._QM[k], self._VM[k] = m.q, m.v
            self.tripped = self.safety.trip
            self._TICK[k] = time.perf_counter() - t0
            return safe
        self._TC[k] = tau
        if self._record_measured:
            self._QM[k] = m.q
            self._VM[k] = m.v
            if m.tau_J is not None:
                self._TJ[k] = m.tau_J
                self._has_tau_J = True
        if self.injection:
            tau = self.injection.apply(self.t[k], tau, self._FA[k])
        if m.tau_robot is not None:
            self._TR[k] = m.tau_robot
            tau = tau - m.tau_robot
            self._offset = True
        if self._online:
            self.safety.check_state(k, m.t, m.q, m.v)
            tau = self.safety.filter(k, m.t, tau)
        if self.monitor is not None:  # in record mode too: its detections are recorded
            found = self.monitor(m, tau)
            if found is not None:
                self.safety.stop_for_fault(k, m.t, found[0], found[1])
        if self._online:
            self.tripped = self.safety.trip
        if not self._wire_is_cmd or self._offset:
            self._TW[k] = tau
        self._TICK[k] = time.perf_counter() - t0
        return tau

    def sent(self, k: int, command: np.ndarray | None) -> None:
        """Record that a stop, not the loop, set what left at period ``k``."""
        if command is not None:
            self._TW[k] = command

    # ------------------------------------------------------------- the record
    def record(
        self,
        rows: int,
        robot_time: np.ndarray | None,
        cycle: np.ndarray,
        gc_state: str,
        truth: dict[str, np.ndarray] | None = None,
    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], SafetyReport, TickTiming]:
        """The loop's arrays, the controller's states, the safety report, the timing."""
        wire = self._TC if (self._wire_is_cmd and not self._offset) else self._TW
        arrays: dict[str, np.ndarray] = {
            "tau_cmd": self._TC[:rows],
            "command_fault": self._FA[:rows],
            "q_ref": self._QR[:rows],
            "v_ref": self._VR[:rows],
            "a_ref": self._AR[:rows],
        }
        if not (self._wire_is_cmd and not self._offset):
            arrays["tau_sent"] = wire[:rows]
        if self._offset:
            arrays["tau_robot"] = self._TR[:rows]
        if self._record_measured:
            arrays["q_meas"], arrays["v_meas"] = self._QM[:rows], self._VM[:rows]
            if self._has_tau_J:
                arrays["tau_J"] = self._TJ[:rows]
        states: dict[str, np.ndarray] = {}
        col = 0
        for name, shape in self._layout:
            size = int(np.prod(shape))
            states[name] = np.ascontiguousarray(
                self._CS[:rows, col : col + size].reshape((rows, *shape))
            )
            col += size
        if self._online:
            report = self.safety.report(rows, self.tripped is not None)
        else:
            tt = self.t[:rows] if robot_time is None else robot_time[:rows]
            truth = truth or {}
            qm = arrays.get("q_meas", truth.get("q"))
            vm = arrays.get("v_meas", truth.get("v"))
            report = audit(self.safety, tt, qm, vm, wire[:rows]) if qm is not None else None
            if report is None:
                report = SafetyReport(self.safety.limits.mode, self.safety.limits)
            online = tuple(self.safety.trips)  # the monitor's, recorded period by period
            if online:
                from dataclasses import replace

                trips = _first_of_each([*report.trips, *online])
                report = replace(report, trips=trips)
        timing = TickTiming(self._TICK[:rows].copy(), cycle[:rows].copy(), self.dt, gc_state)
        return arrays, states, report, timing


_F8 = np.dtype(np.float64)


def drive(
    backend: RobotBackend,
    loop: ControlLoop,
    *,
    progress: bool | None = None,
    desc: str = "",
    freeze_gc: bool = False,
    keep_errors: bool = False,
) -> Record:
    """Run ``loop`` on ``backend`` for its steps + 1 periods, and return the record.

    The backend is started first and closed in every case. A trip of an online
    safety layer stops the backend and ends the run (the record keeps every
    period up to the trip, with the command the stop sent). Any exception,
    Ctrl+C included, stops the backend first; with ``keep_errors`` the record
    carries it (:attr:`Record.error`, so that the run so far can be saved),
    else it propagates.

    Args:
        freeze_gc: freeze and disable Python's garbage collector during the
            loop (a collection can take longer than a period).
    """
    steps = loop.steps
    N1 = steps + 1
    chunk = max(1, steps // 200)
    bar = tqdm(
        total=steps,
        disable=(not progress) if progress is not None else None,
        unit="step",
        desc=desc or f"run {loop.robot.name}",
        leave=False,
    )
    cycle = np.zeros(N1)
    robot_time = np.empty(N1) if backend.kind != "simulated" else None
    rows = 0
    error: BaseException | None = None
    gc_state = "enabled"
    was_enabled = gc.isenabled()
    if freeze_gc:
        gc.collect()
        gc.freeze()
        gc.disable()
        gc_state = "frozen and disabled during the loop"
    read, step, write = backend.read, loop.step, backend.write
    try:
        backend.start()
        loop.reset(backend.initial_command)
        last_wall = time.perf_counter()
        for k in range(N1):
            m = read()
            now = time.perf_counter()
            if k:
                cycle[k] = now - last_wall
            last_wall = now
            if robot_time is not None:
                robot_time[k] = m.t
            tau = step(m)
            rows = k + 1
            if loop.tripped is not None:
                loop.sent(k, backend.stop())
                break
            write(tau, last=k == steps)
            if k % chunk == 0:
                bar.update(min(chunk, steps - bar.n))
    except BaseException as exc:  # Ctrl+C too: the robot is stopped before anything else
        try:
            backend.stop()
        except Exception:  # noqa: S110 - the robot may have ended the motion itself
            pass
        if not keep_errors:
            raise
        error = exc
    finally:
        bar.close()
        if freeze_gc:
            gc.unfreeze()
            if was_enabled:
                gc.enable()
        backend.close()
    signals = backend.signals(rows)
    arrays, states, report, timing = loop.record(rows, robot_time, cycle, gc_state, truth=signals)
    if robot_time is not None:
        arrays["robot_time"] = robot_time[:rows]
    return Record(rows, arrays, signals, states, report, timing, error)
