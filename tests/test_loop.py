"""The one control loop: simulate() is it, driven by a simulated robot."""

from __future__ import annotations

import numpy as np
import pytest

from ftc_pin import (
    AdaptiveDSMC,
    ComputedTorquePD,
    Controller,
    FaultError,
    LockedJoint,
    LossOfEffectiveness,
    SafetyLimits,
    SimulatedRobot,
    Sinusoid,
    Step,
    StuckActuator,
    load_result,
    save_result,
    simulate,
)
from ftc_pin.faults.actuator import CommandDropout
from ftc_pin.faults.schedules import Window
from ftc_pin.plant import franka_like
from ftc_pin.references import MinimumJerkPath
from ftc_pin.runtime import ControlLoop, drive
from ftc_pin.sim.loop import result_from_record
from ftc_pin.studies.panda import PANDA_WAYPOINTS

FIELDS = ("q", "v", "q_meas", "v_meas", "tau_cmd", "tau_applied", "fault_active")


@pytest.fixture(scope="module")
def path():
    return MinimumJerkPath(PANDA_WAYPOINTS, 1.5)


def _same(a, b, fields=FIELDS):
    for f in fields:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def test_a_loop_built_by_hand_is_simulate(panda, path):
    q0, v0, _ = path.evaluate(0.0)
    preset = franka_like(seed=3)
    faults = [LossOfEffectiveness("panda_joint2", schedule=Step(0.4), factor=0.6)]
    kw = dict(plant=panda, actuators=preset.actuators, sensors=preset.sensors)

    def ctrl():
        return ComputedTorquePD.for_robot(panda, preset.dt, latency=preset.latency)

    ref = simulate(
        panda, ctrl(), path, duration=1.0, dt=preset.dt, q0=q0, v0=v0, faults=faults, **kw
    )
    sim = SimulatedRobot(panda, preset.dt, 1000, q0=q0, v0=v0, faults=faults, **kw)
    c = ctrl()
    loop = ControlLoop(c, path, 1000, safety=SafetyLimits.record_only())
    rec = drive(sim, loop)
    mine = result_from_record(rec, panda, c, path, preset.dt, tuple(faults))
    _same(ref, mine)
    assert ref.safety.trips == mine.safety.trips


def test_a_command_fault_on_the_ideal_plant_is_the_plant_fault(panda, path):
    q0, v0, _ = path.evaluate(0.0)
    for fault in (
        LossOfEffectiveness("panda_joint4", schedule=Step(0.3), factor=0.5),
        StuckActuator("panda_joint2", schedule=Step(0.2), value=3.0),
    ):
        kw = dict(duration=0.8, dt=1e-3, q0=q0, v0=v0)
        in_plant = simulate(panda, AdaptiveDSMC.for_robot(panda, 1e-3), path, faults=[fault], **kw)
        on_cmd = simulate(
            panda, AdaptiveDSMC.for_robot(panda, 1e-3), path, command_faults=[fault], **kw
        )
        _same(in_plant, on_cmd)
        assert on_cmd.faults == (fault,)


def test_a_command_dropout_holds_the_last_command(panda, path):
    q0, v0, _ = path.evaluate(0.0)
    drop = CommandDropout("panda_joint3", schedule=Window(0.2, 0.1))
    res = simulate(
        panda,
        ComputedTorquePD.for_robot(panda, 1e-3),
        path,
        duration=0.5,
        dt=1e-3,
        q0=q0,
        v0=v0,
        command_faults=[drop],
    )
    mask = np.array([drop.holds(t) for t in res.t])
    on = np.flatnonzero(mask)
    assert 95 <= on.size <= 101 and on[0] == 200
    np.testing.assert_array_equal(res.tau_applied[on, 2], res.tau_cmd[199, 2])
    after = on[-1] + 1
    assert res.tau_applied[after, 2] == res.tau_cmd[after, 2] != res.tau_cmd[199, 2]
    np.testing.assert_array_equal(res.tau_applied[~mask, 2], res.tau_cmd[~mask, 2])
    np.testing.assert_array_equal(res.fault_active[:, 2], mask)


def test_a_lock_is_not_a_command(panda, path):
    with pytest.raises(FaultError, match="locks a joint, which is not a command"):
        simulate(
            panda,
            ComputedTorquePD.for_robot(panda, 1e-3),
            path,
            duration=0.1,
            dt=1e-3,
            q0=path.evaluate(0.0)[0],
            command_faults=[LockedJoint("panda_joint1")],
        )


class BangBang(Controller):
    """Gravity plus +-2 N m on joint 2, flipping every period: a chattering law."""

    def update(self, q, v, q_ref, v_ref, a_ref):
        import pinocchio as pin

        self._steps += 1
        tau = pin.computeGeneralizedGravity(self._model, self._data, q).copy()
        tau[1] += 2.0 if self._steps % 2 else -2.0
        return tau


def test_in_simulation_the_layer_records_what_it_would_stop(panda, path):
    q0, v0, _ = path.evaluate(0.0)
    kw = dict(duration=0.5, dt=1e-3, q0=q0, v0=v0)
    recorded = simulate(panda, BangBang(panda, 1e-3), path, **kw)
    assert len(recorded.t) == 501 and not recorded.stopped
    would = recorded.safety.first()
    # in simulation the rate limit starts from the first command: periods 1..25 are limited
    assert would.rule == "chattering" and would.joint == "panda_joint2" and would.k == 25
    assert "would have stopped" in recorded.safety.summary()
    enforced = simulate(panda, BangBang(panda, 1e-3), path, safety=SafetyLimits(), **kw)
    # limited, the +-2 N m wave asks 4 and 1 N m a period in turn: half the periods bind
    trip = enforced.safety.first()
    assert enforced.stopped and trip.rule == "chattering" and 45 <= trip.k <= 55
    assert len(enforced.t) == trip.k + 1
    assert np.abs(np.diff(enforced.extras["tau_sent"][:, 1])).max() <= 1.0 + 1e-12
    # the drive holds what it applied on the period that tripped (no jump)
    np.testing.assert_array_equal(enforced.tau_applied[-1], enforced.tau_applied[-2])


def test_a_healthy_smooth_run_trips_nothing(panda, path):
    q0, v0, _ = path.evaluate(0.0)
    res = simulate(
        panda, ComputedTorquePD.for_robot(panda, 1e-3), path, duration=1.0, dt=1e-3, q0=q0, v0=v0
    )
    assert res.safety.ok and res.safety.mode == "record"
    assert res.timing.tick.shape == (1001,) and np.all(res.timing.tick > 0)


def test_a_simulated_run_round_trips_through_its_log(panda, path, tmp_path):
    q0, v0, _ = path.evaluate(0.0)
    preset = franka_like(seed=1)
    res = simulate(
        panda,
        AdaptiveDSMC.for_robot(panda, preset.dt),
        path,
        duration=0.6,
        dt=preset.dt,
        q0=q0,
        v0=v0,
        faults=[LossOfEffectiveness("panda_joint1", schedule=Step(0.3), factor=0.4)],
        actuators=preset.actuators,
        sensors=preset.sensors,
    )
    f = save_result(res, tmp_path / "run.parquet")
    back = load_result(f)
    _same(res, back, (*FIELDS, "saturated", "rate_limited", "q_ref", "v_ref", "a_ref", "t"))
    assert back.faults == res.faults and back.fault_onset == 0.3
    np.testing.assert_array_equal(back.max_error(0.3), res.max_error(0.3))
    np.testing.assert_array_equal(back.chattering_index(), res.chattering_index())
    for k, x in res.controller_states.items():
        np.testing.assert_array_equal(back.controller_states[k], x)
    assert back.safety.trips == res.safety.trips


def test_a_periodic_reference_keeps_its_period_in_the_log(two_link, tmp_path):
    res = simulate(
        two_link,
        ComputedTorquePD.for_robot(two_link, 1e-3),
        Sinusoid(0.3, 1.0, n=2),
        duration=4.0,
        dt=1e-3,
    )
    back = load_result(save_result(res, tmp_path / "p.parquet"))
    assert back.reference.period == res.reference.period == 1.0
    assert back.torque_reconvergence_time(1, start=0.0) == res.torque_reconvergence_time(
        1, start=0.0
    )


def test_run_on_the_simulated_robot_is_simulate(panda, path):
    """ftc_pin.run drives any backend with the same loop: on SimulatedRobot it is simulate."""
    from ftc_pin import run

    q0, v0, _ = path.evaluate(0.0)
    kw = dict(q0=q0, v0=v0)
    ref = simulate(
        panda, ComputedTorquePD.for_robot(panda, 1e-3), path, duration=0.5, dt=1e-3, **kw
    )
    sim = SimulatedRobot(panda, 1e-3, 500, **kw)
    mine = run(
        sim,
        ComputedTorquePD.for_robot(panda, 1e-3),
        path,
        duration=0.5,
        safety=SafetyLimits.record_only(),
        freeze_gc=False,
    )
    _same(ref, mine)
    assert mine.meta["source"] == "simulated panda"


def test_run_refuses_a_reference_that_starts_away_from_the_robot(panda, path):
    from ftc_pin import run

    q0, _, _ = path.evaluate(0.0)
    away = q0.copy()
    away[2] += 0.2
    sim = SimulatedRobot(panda, 1e-3, 100, q0=away)
    with pytest.raises(FaultError, match=r"starts 0.200 rad from where .* on panda_joint3"):
        run(sim, ComputedTorquePD.for_robot(panda, 1e-3), path, duration=0.1)


def test_a_stage_of_ones_own_reaches_the_result(panda, path):
    """A new actuation stage is one class; what it flags lands in the result, the loop untouched."""
    from ftc_pin import run
    from ftc_pin.plant.stages import ActuationStage, MeasurementStage

    class Deadband(ActuationStage):
        """Torques under 0.5 N m do not move the joint (flags 'deadband')."""

        records = ("deadband",)

        def step(self, t, u):
            small = np.abs(u) < 0.5
            self.flags = {"deadband": small}
            return np.where(small, 0.0, u)

    class Offset(MeasurementStage):
        def step(self, t, q, v):
            q[0] += 0.001
            return q, v

    q0, v0, _ = path.evaluate(0.0)
    sim = SimulatedRobot(
        panda, 1e-3, 300, q0=q0, v0=v0, actuation_stages=[Deadband()], measurement_stages=[Offset()]
    )
    res = run(
        sim,
        ComputedTorquePD.for_robot(panda, 1e-3),
        path,
        duration=0.3,
        safety=SafetyLimits.record_only(),
        freeze_gc=False,
    )
    flags = res.extras["deadband"]
    assert flags.shape == (301, 7) and flags.any()
    np.testing.assert_array_equal(res.tau_applied[flags], 0.0)
    np.testing.assert_array_equal(res.tau_applied[~flags], res.tau_cmd[~flags])
    np.testing.assert_allclose(res.q_meas[:, 0] - res.q[:, 0], 0.001, atol=1e-15)
    with pytest.raises(Exception, match="ActuationStage objects"):
        SimulatedRobot(panda, 1e-3, 10, q0=q0, actuation_stages=[object()])


class NaNAt(Controller):
    """CTC-PD's torque, then NaN from period ``k`` on."""

    def __init__(self, robot, dt, k, exc=None):
        super().__init__(robot, dt)
        self.pd = ComputedTorquePD.for_robot(robot, dt)
        self.k, self.exc = k, exc

    def reset(self):
        super().reset()
        self.pd.reset()

    def update(self, q, v, q_ref, v_ref, a_ref):
        self._steps += 1
        if self._steps > self.k:
            if self.exc is not None:
                raise self.exc
            return np.full(self.robot.nv, np.nan)
        return self.pd.update(q, v, q_ref, v_ref, a_ref)


def test_a_non_finite_command_is_stopped_by_the_layer_and_never_sent(panda, path):
    from ftc_pin import run

    q0, v0, _ = path.evaluate(0.0)
    sim = SimulatedRobot(panda, 1e-3, 200, q0=q0, v0=v0)
    res = run(sim, NaNAt(panda, 1e-3, 50), path, duration=0.2, freeze_gc=False)
    trip = res.safety.first()
    assert res.stopped and trip.rule == "non_finite" and trip.k == 50
    assert len(res.t) == 51
    for name in ("tau_cmd", "tau_applied", "q", "v"):
        assert np.isfinite(getattr(res, name)).all(), name
    np.testing.assert_array_equal(res.extras["tau_sent"][50], res.extras["tau_sent"][49])
    # simulate (the layer recording) still stops with the error that says when and where
    from ftc_pin import DivergenceError

    with pytest.raises(DivergenceError, match=r"step 50\): tau_cmd"):
        simulate(panda, NaNAt(panda, 1e-3, 50), path, duration=0.2, dt=1e-3, q0=q0, v0=v0)


def test_ctrl_c_stops_the_robot_saves_the_run_and_propagates(panda, path, tmp_path):
    from ftc_pin import run

    class Watched(SimulatedRobot):
        stops = 0

        def stop(self):
            Watched.stops += 1
            return super().stop()

    q0, v0, _ = path.evaluate(0.0)
    sim = Watched(panda, 1e-3, 200, q0=q0, v0=v0)
    log = tmp_path / "interrupted.parquet"
    with pytest.raises(KeyboardInterrupt):
        run(
            sim,
            NaNAt(panda, 1e-3, 30, KeyboardInterrupt()),
            path,
            duration=0.2,
            log=log,
            freeze_gc=False,
        )
    assert Watched.stops >= 1
    back = load_result(log)
    assert len(back.t) == 30 and np.isfinite(back.tau_cmd).all()


def test_logs_keep_extras_of_any_shape_and_plain_meta(panda, path, tmp_path):
    import dataclasses

    q0, v0, _ = path.evaluate(0.0)
    res = simulate(
        panda, ComputedTorquePD.for_robot(panda, 1e-3), path, duration=0.05, dt=1e-3, q0=q0, v0=v0
    )
    n = len(res.t)
    extras = {
        "three": np.arange(n * 3.0).reshape(n, 3),
        "cube": np.ones((n, 7, 2)),
        "flag": np.arange(n) % 2 == 0,
    }
    res = dataclasses.replace(res, extras=extras, meta={"gains": {"kp": np.arange(3.0)}})
    back = load_result(save_result(res, tmp_path / "x.parquet"))
    for k, x in extras.items():
        np.testing.assert_array_equal(back.extras[k], x)
    assert back.meta["gains"]["kp"] == [0.0, 1.0, 2.0]
    bad = dataclasses.replace(res, extras={"short": np.zeros(3)})
    with pytest.raises(Exception, match=r"extras\['short'\] has shape \(3,\)"):
        save_result(bad, tmp_path / "y.parquet")


def test_run_checks_its_own_arguments_before_anything_moves(panda, path, tmp_path):
    from ftc_pin import GainError, run

    q0, v0, _ = path.evaluate(0.0)
    ctrl = ComputedTorquePD.for_robot(panda, 1e-3)
    with pytest.raises(GainError, match="start_tolerance"):
        run(
            SimulatedRobot(panda, 1e-3, 100, q0=q0),
            ctrl,
            path,
            duration=0.1,
            start_tolerance=float("nan"),
        )
    with pytest.raises(GainError, match="simulated robot's 100 periods"):
        run(SimulatedRobot(panda, 1e-3, 100, q0=q0), ctrl, path, duration=0.2)
    with pytest.raises(Exception, match="does not exist"):
        run(
            SimulatedRobot(panda, 1e-3, 100, q0=q0),
            ctrl,
            path,
            duration=0.1,
            log=tmp_path / "missing" / "run.parquet",
        )
