"""Benchmark v2: the robot's rules (command filter, reflexes, robot gravity), the mismatch,
the moving paths, the definitions of the row, the paired tests, the stopping rule and the report."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import stats

from ftc_pin import SigmoidFriction, load_robot, simulate
from ftc_pin.analysis.feasibility import required_torque
from ftc_pin.analysis.stats import paired
from ftc_pin.control.registry import build_controller
from ftc_pin.references import FadeOut, MinimumJerkPath, Sinusoid
from ftc_pin.runtime.audit import audit
from ftc_pin.runtime.safety import SafetyLayer, SafetyLimits
from ftc_pin.studies.benchmark import evaluate as ev
from ftc_pin.studies.benchmark.cases import (
    BENCH_ROBOTS,
    DISTURBANCE,
    DURATION,
    MOVE_UNTIL,
    PAYLOADS,
    SPEED_SHARE,
    TEST_SEEDS,
    cases,
    disturbance_of,
    home_of,
    model_of,
    reference_of,
)
from ftc_pin.studies.benchmark.families import family
from ftc_pin.studies.benchmark.page import write_report
from ftc_pin.studies.benchmark.report import pairwise, summarize
from ftc_pin.studies.benchmark.tune import FamilyTuning, binding
from ftc_pin.studies.panda import PANDA_WAYPOINTS
from ftc_pin.studies.rows import _recovery

GAIN = 1e-3 / (1e-3 + 1 / (2 * math.pi * 100.0))


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


# ------------------------------------------------------------------ the robot's rules
def test_the_command_filter_is_libfrankas_lowpass(panda):
    """y_k = g u_k + (1 - g) y_{k-1}, g = dt / (dt + 1 / (2 pi 100)) (lowpass_filter.cpp)."""
    layer = SafetyLayer(panda, 1e-3, SafetyLimits.franka(limit_rate=True))
    assert layer.gain == pytest.approx(GAIN, rel=1e-15)
    rng = np.random.default_rng(0)
    y = None
    for k in range(50):
        u = rng.normal(0, 0.3, 7)
        out = layer.filter(k, k * 1e-3, u)
        want = u if y is None else GAIN * u + (1 - GAIN) * y
        assert np.array_equal(out, want)
        y = out


def test_a_torque_step_trips_the_reflex_only_past_the_filtered_rate(panda):
    """A step of s N m leaves as g s in its first period: a reflex when g s > 1 N m."""
    small, large = 0.99 / GAIN, 1.01 / GAIN
    for step, trips in ((small, False), (large, True)):
        layer = SafetyLayer(panda, 1e-3, SafetyLimits.franka())
        layer.filter(0, 0.0, np.zeros(7))
        layer.filter(1, 1e-3, np.r_[step, np.zeros(6)])
        assert (layer.trip is not None) == trips
        if trips:
            assert layer.trip.rule == "torque_rate" and layer.trip.joint == "panda_joint1"


def test_the_rate_limited_preset_limits_and_never_stops_for_chattering(panda):
    layer = SafetyLayer(panda, 1e-3, SafetyLimits.franka(limit_rate=True))
    last = layer.filter(0, 0.0, np.zeros(7))
    for k in range(1, 400):  # asks for +-10 N m every period: the limit binds every time
        u = np.full(7, 10.0 if k % 2 else -10.0)
        out = layer.filter(k, k * 1e-3, u)
        assert np.all(np.abs(out - last) <= 1.0 + 1e-12)
        last = out
    assert layer.trip is None and not layer.trips


def test_the_audit_filters_as_the_layer_does(panda):
    """Record mode: the audit replays libfranka's filter before the rate rule."""
    lim = SafetyLimits.franka()
    t = np.arange(4) * 1e-3
    q = np.tile(PANDA_WAYPOINTS[0], (4, 1))
    v = np.zeros((4, 7))
    for step, trips in ((0.99 / GAIN, False), (1.01 / GAIN, True)):
        tau = np.zeros((4, 7))
        tau[2:, 2] = step
        rep = audit(SafetyLayer(panda, 1e-3, lim), t, q, v, tau)
        assert any(x.rule == "torque_rate" for x in rep.trips) == trips


def test_the_robot_adds_its_own_gravity_to_the_wire_command(panda):
    """robot_gravity: the wire is tau - g(q_meas); the applied torque is the same run's."""
    ref = MinimumJerkPath(PANDA_WAYPOINTS, 1.5)
    q0, v0, _ = ref.evaluate(0.0)
    runs = []
    for grav in (False, True):
        c = build_controller("computed_torque", panda, 1e-3, "for_robot", {})
        runs.append(
            simulate(panda, c, ref, duration=0.3, dt=1e-3, q0=q0, v0=v0, robot_gravity=grav)
        )
    plain, robot = runs
    g = np.array([panda.gravity_torque(q) for q in robot.q])
    assert np.allclose(robot.extras["tau_robot"], g, atol=1e-9)
    assert np.allclose(robot.extras["tau_sent"], robot.tau_cmd - g, atol=1e-9)
    assert np.allclose(robot.q, plain.q, atol=1e-9) and np.allclose(robot.v, plain.v, atol=1e-7)


# ------------------------------------------------------------------ mismatch and paths
def test_the_oracle_makes_the_drive_cancel_a_known_friction(panda):
    ref = MinimumJerkPath(PANDA_WAYPOINTS, 1.5)
    fric = SigmoidFriction.panda()
    t = np.linspace(0.0, 4.0, 41)
    extra = required_torque(panda, ref, t, fric) - required_torque(panda, ref, t)
    v = ref.sample(t)[1]
    assert np.allclose(extra, np.array([fric.torque(x) for x in v]), atol=1e-12)


def test_a_faded_reference_is_smooth_and_rests_at_its_centre():
    base = Sinusoid([0.3, 0.2], [0.3, 0.45], [0.1, 1.0], [0.5, -0.2])
    r = FadeOut(base, [0.5, -0.2], 4.0, 1.0)
    t = np.linspace(0.0, 6.0, 60001)
    q, v, a = r.sample(t)
    assert np.allclose(np.gradient(q, t, axis=0)[1:-1], v[1:-1], atol=1e-6)
    assert np.allclose(np.gradient(v, t, axis=0)[1:-1], a[1:-1], atol=1e-3)
    b = base.sample(t[t < 4.0])
    assert np.array_equal(q[t < 4.0], b[0])  # untouched before the fade
    rest = t >= r.rest_from
    assert np.allclose(q[rest], [0.5, -0.2]) and np.all(v[rest] == 0) and np.all(a[rest] == 0)


def test_the_test_set_has_the_power_the_issue_asks_for():
    test = cases("panda", "faithful", "test")
    faults = [c for c in test if c.joint is not None]
    assert len(faults) >= 100
    assert {c.joint for c in faults} == set(range(7))  # the shoulder and elbow too
    assert len({c.path for c in faults}) >= 3 and len({c.onset for c in faults}) >= 3
    assert len({c.payload for c in faults}) == len(PAYLOADS["test"])
    assert {c.seed for c in faults} == set(TEST_SEEDS) and len(TEST_SEEDS) >= 5
    assert all(MOVE_UNTIL - c.onset >= 2.0 for c in faults)  # >= 2 s of motion left
    # no coordinate is tied to the factor: every factor meets every payload, onset and seed
    for f in {c.factor for c in faults}:
        mine = [c for c in faults if c.factor == f]
        assert {c.payload for c in mine} == set(range(len(PAYLOADS["test"])))
        assert len({c.onset for c in mine}) >= 3 and {c.seed for c in mine} == set(TEST_SEEDS)
    train = cases("panda", "faithful", "train")
    assert {c.spread for c in train}.isdisjoint({c.spread for c in test})


def test_the_paths_stay_inside_the_limits():
    r = model_of("panda")
    for path in (1, 2, 3, 100):
        q, v, _ = reference_of("panda", path).sample(np.arange(0.0, DURATION, 1e-2))
        assert np.all(q > r.lower_position_limit + 0.05) and np.all(q < r.upper_position_limit)
        assert np.all(np.abs(v) < 0.6 * r.velocity_limit)


@pytest.mark.parametrize("robot", list(BENCH_ROBOTS))
def test_every_robots_paths_ask_at_most_half_its_speed_limits(robot):
    """The Kinova's 0.63 rad/s shoulders shrink its paths; nobody else's path changes."""
    r = model_of(robot)
    for path in (7, 8, 9, 100):
        ref = reference_of(robot, path)
        v = ref.sample(np.arange(0.0, DURATION, 1e-3))[1]
        assert np.all(np.abs(v).max(axis=0) <= SPEED_SHARE * r.velocity_limit * (1 + 1e-9))
        # the amplitude as drawn (the function's own recipe), unchanged but on the Kinova
        lo = np.where(np.isfinite(r.lower_position_limit), r.lower_position_limit, -np.pi)
        hi = np.where(np.isfinite(r.upper_position_limit), r.upper_position_limit, np.pi)
        home = home_of(robot)
        room = np.minimum(home - lo, hi - home)
        amp_max = np.minimum(0.25 * (hi - lo), np.minimum(0.35, 0.8 * room))
        drawn = amp_max * np.random.default_rng([7, path]).uniform(0.6, 1.0, r.nv)
        amp = np.asarray(ref.reference.amplitude)
        if robot == "kinova":
            assert np.all(amp <= drawn) and np.any(amp < drawn)
        else:
            assert np.array_equal(amp, drawn)


def test_the_disturbance_asks_no_more_acceleration_than_on_the_panda():
    """0.2 N m everywhere but on the Kinova, whose amplitude gives the Panda's ||H^-1 d||."""

    def norm(k):
        return np.abs(np.linalg.inv(model_of(k).mass_matrix(home_of(k)))).sum(axis=1).max()

    for k in ("panda", "ur5", "two_link"):
        assert disturbance_of(k) == DISTURBANCE == 0.2
        assert cases(k, "ideal", "test")[0].rig().disturbance.amplitude == 0.2
    a = disturbance_of("kinova")
    assert 0 < a < 0.01
    assert a * norm("kinova") == pytest.approx(DISTURBANCE * norm("panda"), rel=1e-12)
    rig = cases("kinova", "faithful", "test")[0].rig()
    assert rig.disturbance.amplitude == a  # the faithful plant has no Panda friction


def test_a_healthy_kinova_passes_its_scenario_untuned():
    """With the paper's 0.2 N m its wrist asked 257 rad/s^2 and the CTC-PID diverged."""
    c = next(c for c in cases("kinova", "ideal", "test") if c.joint is None)
    row = ev.run_case(("CTC-PID", {}, c))
    assert row["status"] == "ok" and row["recovered"] and row["worst_motion"] < 0.005


# ------------------------------------------------------------------ the row's definitions
def _fake(t, z, zd):
    return SimpleNamespace(t=t, z=z, z_dot=zd)


def test_recovered_means_back_in_both_bands_while_moving_and_for_good():
    t = np.arange(0.0, DURATION + 1e-9, 1e-3)
    z = np.zeros((t.size, 2))
    zd = np.zeros((t.size, 2))
    z[(t > 2.0) & (t < 3.0), 1] = 0.05  # out of the position band until 3 s
    assert _recovery(_fake(t, z, zd), 1.9, ev.WINDOW, ev.JUDGING) == pytest.approx(3.0, abs=1e-3)
    zd[(t > 3.2) & (t < 3.3), 0] = 0.2  # then out of the speed band once more
    assert _recovery(_fake(t, z, zd), 1.9, ev.WINDOW, ev.JUDGING) == pytest.approx(3.3, abs=1e-3)
    zd[(t > MOVE_UNTIL - 0.4) & (t < MOVE_UNTIL - 0.3), 0] = 0.2  # too late: < 0.5 s held
    assert _recovery(_fake(t, z, zd), 1.9, ev.WINDOW, ev.JUDGING) == math.inf
    zd[:] = 0.0
    z[t > MOVE_UNTIL, 0] = 0.5  # settling after the motion ends does not count either way
    assert _recovery(_fake(t, z, zd), 1.9, ev.WINDOW, ev.JUDGING) == pytest.approx(3.0, abs=1e-3)


def test_a_failed_run_costs_the_most_and_counts_as_the_bound():
    base = {"status": "ok", "worst_motion": 0.3, "recovered": False}
    assert ev.cost(base) == pytest.approx(1.3)
    assert ev.cost({**base, "recovered": True}) == pytest.approx(0.3)
    assert ev.cost({**base, "status": "aborted"}) == 12.0
    assert ev.cost({**base, "worst_motion": 5.0}) == pytest.approx(2.0)


# ------------------------------------------------------------------ the paired tests
def test_paired_tests_are_the_exact_mcnemar_and_wilcoxon():
    ra = np.array([True] * 8 + [False] * 1 + [True] * 10)
    rb = np.array([False] * 8 + [True] * 1 + [True] * 10)
    assert ra.size == rb.size
    rng = np.random.default_rng(1)
    ea, eb = rng.uniform(0, 1, ra.size), rng.uniform(0, 1, ra.size)
    p = paired(ra, rb, ea, eb)
    assert (p.only_a, p.only_b) == (8, 1)
    assert p.p_mcnemar == pytest.approx(2 * (1 + 9) / 2**9)  # two-sided binomial, n = 9
    assert p.p_wilcoxon == pytest.approx(stats.wilcoxon(ea, eb).pvalue)
    same = paired(ra, ra, ea, ea)
    assert same.p_mcnemar == 1.0 and same.p_wilcoxon == 1.0


# ------------------------------------------------------------------ the stopping rule
def test_a_tuning_stops_on_a_plateau_not_before_its_minimum(tmp_path):
    t = FamilyTuning("two_link", "ideal", "CTC-PD", 40, 0, str(tmp_path), 3, 6)
    costs = [1.0, 0.5, 0.6, 0.7, 0.8]
    t.done = [{"number": i, "cost": c, "params": {}} for i, c in enumerate(costs)]
    assert t.stagnant == 3 and not t.finished  # stagnant, but fewer than 6 trials
    t.done.append({"number": 5, "cost": 0.9, "params": {}})
    assert t.finished and t.converged
    t.done.append({"number": 6, "cost": 0.1, "params": {}})
    assert t.stagnant == 0 and not t.finished


def test_a_parameter_at_an_edge_of_its_box_is_reported():
    lo, hi, _ = family("CTC-PD").space["omega"]
    assert binding("CTC-PD", {"omega": hi, "zeta": 1.0}) == [
        f"omega at {hi:.3g} (high edge {hi:g})"
    ]
    assert binding("CTC-PD", {"omega": lo * 1.01, "zeta": 2.0}) == [
        f"omega at {lo * 1.01:.3g} (low edge {lo:g})",
        "zeta at 2 (high edge 2)",
    ]
    # 3 % of the box's log-width from an edge binds; 5 % does not
    edge = hi * (lo / hi) ** 0.029
    assert binding("CTC-PD", {"omega": edge, "zeta": 1.0}) == [
        f"omega at {edge:.3g} (high edge {hi:g})"
    ]
    inner = lo * (hi / lo) ** 0.05
    assert binding("CTC-PD", {"omega": inner, "zeta": 1.0}) == []
    assert binding("CTC-PD", {"omega": 1.0, "zeta": 1.0}) == []


def test_the_page_shows_the_boxes_the_presets_were_tuned_in():
    from ftc_pin.studies.benchmark.curves import box_table

    old = {"controller": "CTC-PD", "box": {"omega": [0.2, 6.0], "zeta": [0.5, 2.0]}}
    lines = box_table({"presets": [old, {**old, "seed": 1}]})
    assert "| CTC-PD | omega | 0.2 | 6 | 1 |" in lines  # the preset's, not today's box
    assert sum(line.startswith("| CTC-PD |") for line in lines) == 2  # once per controller
    lo, hi, start = family("SMC").space["robust"]
    lines = box_table({"presets": [{"controller": "SMC"}]})  # written before boxes were kept
    assert f"| SMC | robust | {lo:g} | {hi:g} | {start:g} |" in lines


# ------------------------------------------------------------------ the report
def _row(ctrl, k, recovered, status="ok", rms=0.01, rerun=False, healthy=False):
    return {
        "robot": "panda",
        "plant": "faithful",
        "controller": ctrl,
        "tuning": "tuned",
        "case": f"case {k}",
        "joint": -1 if healthy else k % 7,
        "factor": 0.5,
        "onset": 1.0 + k,
        "path": 1,
        "payload": 0,
        "healthy": healthy,
        "feasible": True,
        "why": "",
        "status": status,
        "reflex": "torque_rate" if status == "aborted" else "",
        "recovered": recovered,
        "recover_time": 0.5 if recovered else math.inf,
        "rms_motion": rms if status == "ok" else 1.0,
        "worst_motion": 2 * rms if status == "ok" else 1.0,
        "jitter_rest": 0.01 if status == "ok" else math.nan,
        "filter_active": 0.1,
        "rate_limited": 0.0,
        "peak_effort": 0.5,
        "rerun": rerun,
    }


def test_the_report_puts_the_simpler_winner_first_and_counts_aborts(tmp_path):
    rows = []
    for k in range(20):
        rows.append(_row("CTC-PD", k, True, rms=0.01))
        ok = k < 5
        rows.append(_row("DSMC per joint", k, ok, status="ok" if ok else "aborted"))
        rows.append(_row("DSMC per joint", k, k < 6, rerun=True))  # k = 5 flips
    rows.append(_row("CTC-PD", 99, True, healthy=True))
    rows.append(_row("DSMC per joint", 99, True, healthy=True))
    summary = summarize(rows)
    dsmc = next(s for s in summary if s["controller"] == "DSMC per joint")
    assert dsmc["recovered"] == 5 and dsmc["aborted"] == 15 and dsmc["fragile"] == 1
    assert dsmc["median rms |z| moving [rad]"].value == 1.0  # aborted runs count as the bound
    pair = pairwise(summary)[0]["test"]
    assert pair.n == 20 and {pair.only_a, pair.only_b} == {0, 15}
    doc = {"provenance": {"optimiser": "o", "budget": "b", "objective": "j"}, "presets": []}
    text = write_report(summary, doc, tmp_path / "b.md", command="c", timing={}).read_text()
    verdict = text.split("## Verdict")[1].split("##")[0]
    assert "The simpler controller wins: CTC-PD" in verdict
    assert "The project's target is **not met**" in verdict
    assert "trips no reflex: no (15 aborted recoverable runs: torque_rate 15; 0 aborted" in verdict


def test_every_family_bounds_its_whole_command_at_the_same_rate(panda):
    """The same bound and hedge for every family: a RateLimited law, or the observer's
    command_rate (the clamp before the observer), never both and never another rate."""
    from ftc_pin.active import ObserverCompensated
    from ftc_pin.control.rate import RateLimited
    from ftc_pin.studies.benchmark.families import COMMAND_RATE, FAMILIES, HEDGE

    for name, fam in FAMILIES.items():
        ctrl = fam.make(panda, 1e-3)
        if fam.active:
            assert isinstance(ctrl, ObserverCompensated), name
            assert ctrl.command_rate == COMMAND_RATE and ctrl.rate_limit is None, name
        else:
            assert isinstance(ctrl, RateLimited) and ctrl.rate == COMMAND_RATE, name
            assert not isinstance(ctrl.inner, (RateLimited, ObserverCompensated)), name
        assert ctrl.hedge == HEDGE, name
        assert [n for n, _ in ctrl.state_layout()][-2:] == ["rate_limited", "hedge"], name


def test_the_report_says_in_how_many_runs_a_controllers_own_bound_acted():
    rows = [_row("CTC-PD", k, True) for k in range(4)]
    for r, share in zip(rows, (0.0, 0.002, 0.015, 0.0)):
        r["self_limited"] = share
    s = summarize(rows)[0]
    assert s["own rate bound"] == "2/4 runs, max 1.5 %"
    assert summarize([_row("CTC-PD", 0, True)])[0]["own rate bound"] == "n/a"  # older rows
