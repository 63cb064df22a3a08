"""The benchmark is a campaign plus the tuner (issue 18, item 7): one scenario description.

A benchmark case is a :class:`~ftc_pin.studies.campaign.spec.ScenarioSpec`
(``Case.spec``), a family with its parameters a
:class:`~ftc_pin.studies.controllers.ControllerSpec` (``Family.spec``), and the
benchmark's row is the campaign's ``run_scenario`` row with the case's columns.
A campaign written in TOML can name the benchmark's paths
(``reference = { kind = "multisine", path = N }``) and so run its scenarios.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ftc_pin.active import ObserverCompensated
from ftc_pin.control.rate import RateLimited
from ftc_pin.control.registry import build_controller
from ftc_pin.exceptions import CampaignError, GainError
from ftc_pin.studies import paths
from ftc_pin.studies.benchmark import evaluate as ev
from ftc_pin.studies.benchmark.cases import (
    DT,
    DURATION,
    PAYLOADS,
    Case,
    cases,
    disturbance_of,
    home_of,
    model_of,
    reference_of,
)
from ftc_pin.studies.benchmark.families import COMMAND_RATE, DESIGN, FAMILIES, HEDGE, family
from ftc_pin.studies.campaign.run import run_scenario
from ftc_pin.studies.campaign.toml import campaign_from_dict
from ftc_pin.studies.controllers import ControllerSpec, assemble
from ftc_pin.studies.rows import Judging

GRID = np.arange(0.0, DURATION, 1e-2)


def _same_reference(a, b) -> None:
    for x, y in zip(a.sample(GRID), b.sample(GRID), strict=True):
        np.testing.assert_array_equal(x, y)


def _test_fault(robot: str, plant: str, joint: int):
    return next(c for c in cases(robot, plant, "test") if c.joint == joint)


@pytest.mark.parametrize("robot", ["panda", "kinova", "two_link"])
def test_the_multisine_path_is_the_benchmarks_path(robot):
    """Through the campaign's route (the spec's reference table, its home as a list of
    floats, the campaign's reference builder) as through the benchmark's."""
    case = next(c for c in cases(robot, "ideal", "test") if c.joint is not None)
    built = case.spec(family("CTC-PD").spec()).scenario().reference
    _same_reference(built, reference_of(robot, case.path))
    _same_reference(paths.multisine(model_of(robot), 8, home_of(robot)), reference_of(robot, 8))


# computed by the code before the benchmark became a campaign (commit 064b659), whose
# paths and runs were built by the benchmark's own code: the new path must give them
GOLDEN_AMPLITUDES = {
    ("panda", 7): [0.23358270725447816, 0.22650597568987443, 0.2732730940364457,
                   0.2904502788282943, 0.2858202525432035, 0.2777985643164994,
                   0.25956211803225077],
    # the Kinova's shoulders shrunk to half their speed limits (SPEED_SHARE)
    ("kinova", 8): [0.18049101165762158, 0.18330785876756456, 0.1502412020735729,
                    0.18832314396247052, 0.22694898993544077, 0.19022509025415685],
}  # fmt: skip


@pytest.mark.parametrize("robot, path", sorted(GOLDEN_AMPLITUDES))
def test_the_paths_are_those_of_the_code_before(robot, path):
    got = reference_of(robot, path).reference.amplitude
    np.testing.assert_allclose(got, GOLDEN_AMPLITUDES[robot, path], rtol=1e-12)


def test_the_runs_are_those_of_the_code_before():
    """Two-link, ideal plant, healthy path 7 (smooth, not chaotic: a tolerance covers
    another machine's last digits)."""
    case = Case("two_link", "ideal", None, 1.0, 0.0, 31, "test", 7, 0, 1300)  # its test[0]
    golden = {
        "SMC": (8.705052632209697e-06, 1.2953641075508227e-05, 103.88067253337141),
        "CTC-PD + observer": (4.8118519562363555e-06, 6.735110796129984e-06, 99.2108292062781),
    }
    for name, (rms, worst, rate) in golden.items():
        row = ev.run_case((name, {}, case))
        assert row["status"] == "ok" and row["recovered"] and row["recover_time"] == 0.0
        assert (row["rms_motion"], row["worst_motion"], row["max_rate"]) == pytest.approx(
            (rms, worst, rate), rel=1e-6
        )


def test_a_case_spec_builds_the_cases_plant_reference_fault_and_controller():
    case = _test_fault("panda", "faithful", 3)
    params = {"omega": 2.0, "K_O": 50.0}
    spec = case.spec(family("CTC-PD + observer").spec(params))
    s = spec.scenario()
    rig = case.rig()
    assert s.actuators == rig.actuators and s.sensors == rig.sensors
    assert s.safety == rig.safety and s.robot_gravity is rig.robot_gravity
    assert s.plant.nv == 7 and s.plant is not s.robot  # the true arm, not the model
    assert np.allclose(
        s.plant.mass_matrix(home_of("panda")), rig.plant.mass_matrix(home_of("panda"))
    )
    _same_reference(s.reference, case.reference())
    q0, v0, _ = case.reference().evaluate(0.0)
    np.testing.assert_array_equal(s.q0, q0)
    np.testing.assert_array_equal(s.v0, v0)
    (f,) = s.faults
    assert (f.joint, spec.factor, spec.onset) == ("panda_joint4", case.factor, case.onset)
    assert s.duration == DURATION and s.dt == DT
    v = np.linspace(-0.5, 0.7, 7)  # the Panda's friction and the disturbance, both
    np.testing.assert_array_equal(
        s.disturbance(1.0, home_of("panda"), v), rig.disturbance(1.0, home_of("panda"), v)
    )
    assert np.any(s.disturbance(1.0, home_of("panda"), v) != 0.2 * np.sin(v))
    assert isinstance(s.controller, ObserverCompensated)
    assert np.all(s.controller.observer.gain == 50.0)
    assert case.label in s.name
    judging, window = spec.judging()
    assert judging == ev.JUDGING and window == ev.WINDOW


def test_a_healthy_ideal_case_has_no_fault_and_the_ideal_plant():
    case = cases("panda", "ideal", "test")[0]
    spec = case.spec(family("CTC-PD").spec())
    assert spec.fault_kind is None and spec.robot.plant == {}
    s = spec.scenario()
    assert s.faults == () and s.actuators is None and s.safety is None
    assert isinstance(s.controller, RateLimited)


def test_a_campaign_written_by_hand_is_the_benchmarks_scenario():
    """The same recipe, hence the same scenario id, from a TOML-shaped campaign."""
    case = _test_fault("panda", "faithful", 1)
    mass, com = PAYLOADS["test"][case.payload]
    pid = family("CTC-PID").spec({"omega": 1.5, "ki": 0.3})
    d = {
        "campaign": {
            "name": "bench",
            "duration": DURATION,
            "dt": DT,
            "min_hold": ev.JUDGING.min_hold,
            "position_band": ev.JUDGING.position_band,
            "speed_band": ev.JUDGING.speed_band,
            "healthy_from": ev.HEALTHY_FROM,
        },
        "robots": [
            {
                "source": "panda",
                "gravity": 9.81,
                "reference": {
                    "kind": "multisine",
                    "path": case.path,
                    "home": [float(x) for x in home_of("panda")],
                },
                "start_on_reference": True,
                "plant": {
                    "preset": "faithful",
                    "payload": {"link": "panda_link7", "mass": mass, "com": list(com)},
                    "spread": case.spread,
                    "friction": "panda",
                    "seed": case.seed,
                },
            }
        ],
        "controllers": [
            {
                "name": pid.name,
                "kind": pid.kind,
                "gains": "for_robot",
                "options": dict(pid.options),
                "command_rate": COMMAND_RATE,
                "hedge": HEDGE,
            }
        ],
        "faults": {"joints": ["panda_joint2"], "factors": [case.factor], "onsets": [case.onset]},
        "disturbance": {"kind": "sinusoidal_velocity", "amplitude": disturbance_of("panda")},
    }
    (ours,) = campaign_from_dict(d).scenarios()
    assert ours.id == case.spec(pid, ev.JUDGING, ev.HEALTHY_FROM).id


def test_a_benchmark_row_is_the_campaign_row_with_the_cases_columns():
    case = cases("two_link", "faithful", "train")[1]
    row = ev.run_case(("DSMC per joint", {"omega": 1.2}, case))
    ran = run_scenario(case.spec(family("DSMC per joint").spec({"omega": 1.2})))
    assert row["status"] == ran["status"] == "ok", (row["error"], ran["error"])
    for k in ("recovered", "rms_motion", "worst_motion", "max_rate", "feasible", "xi_hat_end"):
        assert row[k] == ran[k] or (math.isnan(row[k]) and math.isnan(ran[k])), k
    assert (row["robot"], row["plant"], row["joint"]) == ("two_link", "faithful", case.joint)
    assert row["cost"] == pytest.approx(ran["worst_motion"] + (0.0 if ran["recovered"] else 1.0))


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_a_familys_spec_builds_what_make_builds(name):
    fam = family(name)
    model = model_of("two_link")
    params = {k: math.sqrt(lo * hi) for k, (lo, hi, _) in fam.space.items()}
    spec = fam.spec(params)
    assert isinstance(spec, ControllerSpec) and spec.gains == "for_robot"
    assert spec.command_rate == COMMAND_RATE and spec.hedge == HEDGE
    assert (spec.observer is not None) is fam.active
    assert {**DESIGN, **fam.fixed}.items() <= dict(spec.options).items()  # law, bandwidth
    # what a family built before it had a spec (commit 064b659's Family.make), by hand
    opts = {fam.options[k]: float(v) for k, v in params.items() if k in fam.options}
    opts.update({**DESIGN, **fam.fixed, "latency": 0.003})
    a, bare = (
        assemble(
            build_controller(fam.kind, model, DT, "for_robot", opts),
            observer=float(params["K_O"]) if fam.active else None,
            command_rate=COMMAND_RATE,
            hedge=h,
        )
        for h in (HEDGE, None)
    )
    b = spec.build(model, DT, latency=0.003)
    c = fam.make(model, DT, params, latency=0.003)
    assert type(a) is type(b) is type(c)
    q = np.array([0.3, -0.2])
    for ctrl in (a, b, c, bare):
        ctrl.reset()
    hedged = False
    z = np.zeros(2)
    for k in range(200):  # periods enough for the states (integrators, observer, bound, hedge)
        qk = q + 0.0001 * k  # towards a reference 0.02 rad away: the bound binds, then lets go
        ua = a.update(qk, z, q + 0.02, z, z)
        ub = b.update(qk, z, q + 0.02, z, z)
        uc = c.update(qk, z, q + 0.02, z, z)
        un = bare.update(qk, z, q + 0.02, z, z)
        np.testing.assert_array_equal(ua, ub)
        np.testing.assert_array_equal(ua, uc)
        hedged |= not np.array_equal(ua, un)
    assert hedged  # the comparison sees the hedge: unhedged, the commands part


def test_a_familys_spec_refuses_an_unknown_parameter_naming_it():
    with pytest.raises(GainError, match=r"params.gamma"):
        family("SMC").spec({"gamma": 1.0})


def _multisine_campaign(reference: dict) -> dict:
    return {
        "campaign": {"name": "m", "duration": DURATION, "dt": DT, "min_hold": 0.5},
        "robots": [{"source": "panda", "reference": reference, "start_on_reference": True}],
        "controllers": [{"name": "PD", "kind": "computed_torque", "gains": "for_robot"}],
        "faults": {"healthy": True},
    }


def test_a_campaign_multisine_without_home_moves_about_the_middle_of_the_ranges():
    (s,) = campaign_from_dict(_multisine_campaign({"kind": "multisine", "path": 3})).scenarios()
    r = model_of("panda")
    middle = 0.5 * (r.lower_position_limit + r.upper_position_limit)
    _same_reference(s.scenario().reference, paths.multisine(r, 3, middle))
    np.testing.assert_array_equal(s.scenario().reference.center, middle)


@pytest.mark.parametrize(
    "reference, match",
    [
        ({"kind": "multisine"}, r"path.*whole number >= 0.*multisine"),
        ({"kind": "multisine", "path": -1}, r"reference.path = -1.*whole number >= 0"),
        ({"kind": "multisine", "path": 1.5}, r"reference.path = 1.5"),
        ({"kind": "multisine", "path": 1, "segment": 2.0}, r"unknown key.*'segment'.*home, path"),
        ({"kind": "multisine", "path": 1, "home": "up"}, r"reference.home = 'up'"),
        ({"kind": "multisine", "path": True}, r"reference.path = True"),
        ({"kind": "multisine", "path": 1, "home": 0.3}, r"reference.home = 0.3"),
        ({"kind": "multisine", "path": 1, "home": [0.0, float("nan")]}, r"home\[1\] = nan"),
    ],
)
def test_a_bad_multisine_reference_is_refused_naming_the_key(reference, match):
    with pytest.raises(CampaignError, match=match):
        campaign_from_dict(_multisine_campaign(reference))


@pytest.mark.parametrize(
    "home, match",
    [
        ([0.0] * 6, r"home.*7 finite joint positions"),
        ([0.0, -0.3, 0.0, 1.0, 0.0, 1.8, 0.8], r"home\[3\] = 1.0.*panda_joint4's range"),
    ],
)
def test_a_home_the_arm_cannot_take_is_refused_before_any_run(home, match):
    """Checked against the robot, so at ``check()``: its joints (locked ones gone) and ranges."""
    c = campaign_from_dict(_multisine_campaign({"kind": "multisine", "path": 1, "home": home}))
    with pytest.raises(CampaignError, match=match):
        c.check()


def test_a_home_on_a_robot_with_locked_joints_has_one_position_per_free_joint():
    d = _multisine_campaign({"kind": "multisine", "path": 1, "home": [0.0] * 7})
    d["robots"][0]["locked_joints"] = ["panda_joint7"]
    with pytest.raises(CampaignError, match=r"home.*6 finite joint positions"):
        campaign_from_dict(d).check()
    d["robots"][0]["reference"]["home"] = [0.0, -0.3, 0.0, -2.0, 0.0, 1.8]
    (s,) = campaign_from_dict(d).scenarios()
    assert s.scenario().reference.n == 6


def test_equal_paths_written_differently_are_the_same_scenario():
    a = campaign_from_dict(_multisine_campaign({"kind": "multisine", "path": 3.0, "home": [0] * 7}))
    b = campaign_from_dict(_multisine_campaign({"kind": "multisine", "path": 3, "home": [0.0] * 7}))
    assert a.scenarios()[0].id == b.scenarios()[0].id
    assert a.robots[0].reference == {"kind": "multisine", "path": 3, "home": [0.0] * 7}


def test_a_continuous_joint_moves_by_the_capped_amplitude_about_any_home():
    r = model_of("kinova")
    free = np.flatnonzero(~np.isfinite(r.upper_position_limit))
    assert free.size  # the Jaco has continuous joints
    home = home_of("kinova").copy()
    home[free] = 9.0  # past pi: the room on an unbounded side is not the +-pi fallback
    amp = paths.multisine(r, 8, home).reference.amplitude
    assert np.all(amp > 0) and np.all(amp[free] <= 0.35)
    np.testing.assert_allclose(  # as about 0 (the fade's rounding about 9 rad aside)
        amp[free], reference_of("kinova", 8).reference.amplitude[free], rtol=1e-12
    )


def test_a_case_spec_refuses_judging_rules_a_scenario_cannot_keep():
    case = cases("two_link", "ideal", "train")[0]
    with pytest.raises(GainError, match=r"judging.diverged = 2.0"):
        case.spec(family("CTC-PD").spec(), Judging(diverged=2.0))


def test_a_run_whose_controller_fails_to_build_keeps_its_feasibility():
    """Feasibility is the plant's, found before the controller is built: a failed build
    of an infeasible fault's controller is not reported as a recoverable fault missed."""
    from ftc_pin.analysis.feasibility import check_feasible

    def infeasible(c):
        rig = c.rig()
        return not check_feasible(
            rig.plant, c.reference(), c.faults(), DURATION, disturbance=rig.disturbance
        ).recoverable

    case = next(c for c in cases("panda", "faithful", "test") if c.factor == 0.2 and infeasible(c))
    broken = ControllerSpec("broken", "computed_torque", "no_such_preset")
    row = run_scenario(case.spec(broken))
    assert row["status"] == "failed" and "no_such_preset" in row["error"]
    assert row["feasible"] is False and row["why"]


def test_the_fair_robots_script_replaces_the_disturbance_it_says_it_does():
    """``scripts/fair_robots.py`` compares the Kinova's scaled disturbance with the paper's
    0.2 N m; it once patched a function the benchmark no longer called, and its 0.2 N m
    runs silently repeated the scaled ones."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "fair_robots.py"
    spec = importlib.util.spec_from_file_location("fair_robots", path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    case = next(c for c in cases("kinova", "ideal", "test") if c.joint is None)
    scaled, paper = script._row("CTC-PD", case), script._row("CTC-PD", case, 0.2)
    assert "recovered" in scaled and scaled != paper
    assert "diverged" in paper or "not in the bands" in paper


def test_a_replaced_disturbance_is_the_one_the_run_feels():
    import dataclasses

    spec = cases("two_link", "ideal", "test")[0].spec(family("CTC-PD").spec())
    loud = dataclasses.replace(spec, disturbance={"kind": "sinusoidal_velocity", "amplitude": 0.5})
    v = np.array([0.3, -0.7])
    assert np.allclose(loud.scenario().disturbance(0.0, v, v), 0.5 * np.sin(v))
    assert np.allclose(
        spec.scenario().disturbance(0.0, v, v), disturbance_of("two_link") * np.sin(v)
    )
