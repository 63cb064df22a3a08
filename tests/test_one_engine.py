"""One experiment engine: campaigns and the benchmark share the plant builder, the row
schema, the judging rules and the controller assembly (issue 18, item 7)."""

from __future__ import annotations

import math
import warnings
from types import SimpleNamespace

import numpy as np
import pytest

from ftc_pin.active import ObserverCompensated
from ftc_pin.control.rate import RateLimited
from ftc_pin.exceptions import CampaignError
from ftc_pin.references import FadeOut, MinimumJerkPath, Sinusoid
from ftc_pin.studies.benchmark import evaluate as ev
from ftc_pin.studies.benchmark.cases import DURATION, cases, reference_of
from ftc_pin.studies.benchmark.families import COMMAND_RATE, family
from ftc_pin.studies.campaign.run import run_scenario
from ftc_pin.studies.campaign.storage import ROW_COLUMNS
from ftc_pin.studies.campaign.toml import campaign_from_dict
from ftc_pin.studies.panda import PANDA_WAYPOINTS
from ftc_pin.studies.rows import METRICS, REST_AFTER, Judging, Window, judge, window_of


def _panda_campaign(plant: dict, controllers: list[dict], **faults) -> dict:
    return {
        "campaign": {"name": "one", "duration": 7.0, "dt": 1e-3},
        "robots": [
            {
                "source": "panda",
                "reference": {"kind": "panda_path", "segment": 2.0},
                "start_on_reference": True,
                "plant": plant,
            }
        ],
        "controllers": controllers,
        "faults": faults or {"healthy": True},
        "disturbance": {"kind": "sinusoidal_velocity", "amplitude": 0.2},
    }


PID = {
    "name": "CTC-PID",
    "kind": "computed_torque_pid",
    "gains": "for_robot",
    "options": {"bandwidth": "uniform"},
    "command_rate": COMMAND_RATE,
}


def test_a_faithful_campaign_plant_is_the_benchmarks_plant():
    """The same builder: the drive, sensors, rules, gravity, latency and friction."""
    c = campaign_from_dict(
        _panda_campaign({"preset": "faithful", "seed": 31, "spread": 1000}, [PID])
    )
    s = c.scenarios()[0].scenario()
    bench = cases("panda", "faithful", "test")[0].rig()
    assert s.actuators == bench.actuators
    assert s.safety == bench.safety and s.robot_gravity is True
    assert s.sensors.velocity == "measured" and s.sensors.seed == 31
    # friction first, then the disturbance: the benchmark's sum
    assert type(s.disturbance) is type(bench.disturbance)
    assert [repr(d) for d in s.disturbance.parts] == [repr(d) for d in bench.disturbance.parts]
    # the spread changes the true arm; the model stays the controller's
    q = np.zeros(s.robot.nv)
    assert s.plant is not None
    assert not np.allclose(s.plant.mass_matrix(q), s.robot.mass_matrix(q))
    # a for_robot design on a faithful plant is given the loop's latency, as a family is
    ctrl = s.controller
    assert isinstance(ctrl, RateLimited) and ctrl.rate == COMMAND_RATE
    fam = family("CTC-PID").make(s.robot, 1e-3, {}, latency=bench.latency, drive=bench.actuators)
    assert ctrl.inner.gains == fam.inner.gains


def test_friction_defaults_to_the_panda_on_the_faithful_panda_and_can_be_switched_off():
    on = campaign_from_dict(_panda_campaign({"preset": "faithful"}, [PID])).scenarios()[0]
    off = campaign_from_dict(
        _panda_campaign({"preset": "faithful", "friction": "none"}, [PID])
    ).scenarios()[0]
    assert len(on.scenario().disturbance.parts) == 2
    assert not hasattr(off.scenario().disturbance, "parts")
    with pytest.raises(CampaignError, match=r"plant.friction = 'gaz'.*one of none, panda"):
        campaign_from_dict(_panda_campaign({"preset": "faithful", "friction": "gaz"}, [PID]))
    with pytest.raises(CampaignError, match=r"plant.spread = -1"):
        campaign_from_dict(_panda_campaign({"preset": "faithful", "spread": -1}, [PID]))


def test_a_faithful_plant_at_another_period_is_refused_naming_it():
    d = _panda_campaign({"preset": "faithful"}, [PID])
    d["campaign"]["dt"] = 5e-4
    with pytest.raises(CampaignError, match=r"faithful.*1 kHz") as err:
        campaign_from_dict(d).check()
    msg = str(err.value)
    assert "campaign.dt = 0.0005 does not suit plant.preset = 'faithful'" in msg
    assert msg.count("robot 'panda'") == 1 and "gain" not in msg


def test_a_misspelled_gain_preset_lists_the_names_that_are_valid():
    d = _panda_campaign({"preset": "faithful"}, [{**PID, "gains": "for_robt"}])
    with pytest.raises(CampaignError, match=r"'for_robt'.*one of 'for_robot', or a table"):
        campaign_from_dict(d).check()


def test_a_campaign_controller_with_an_observer_is_the_active_family():
    ctrl = {
        "name": "DSMC + obs",
        "kind": "adaptive_dsmc",
        "gains": "for_robot",
        "options": {"law": "per_joint", "bandwidth": "uniform"},
        "observer": 30.0,
        "command_rate": COMMAND_RATE,
    }
    s = campaign_from_dict(_panda_campaign({"preset": "faithful"}, [ctrl])).scenarios()[0]
    got = s.scenario().controller
    assert isinstance(got, ObserverCompensated)
    assert got._slew is not None and np.all(got.observer.gain == 30.0)
    with pytest.raises(CampaignError, match=r"controllers\[0\].observer = -3"):
        campaign_from_dict(_panda_campaign({}, [{**ctrl, "observer": -3}]))
    with pytest.raises(CampaignError, match=r"controllers\[0\].command_rate = 'fast'"):
        campaign_from_dict(_panda_campaign({}, [{**ctrl, "command_rate": "fast"}]))


def test_a_campaign_controller_hedges_its_bound_and_a_bad_hedge_is_refused_by_name():
    got = campaign_from_dict(_panda_campaign({"preset": "faithful"}, [{**PID, "hedge": 10.0}]))
    ctrl = got.scenarios()[0].scenario().controller
    assert isinstance(ctrl, RateLimited) and ctrl.hedge == 10.0 and ctrl.rate == COMMAND_RATE
    no_rate = {k: v for k, v in PID.items() if k != "command_rate"}
    for bad, match in (
        ({**no_rate, "hedge": 10.0}, r"controllers\[0\].hedge = 10.0 without a command_rate"),
        ({**PID, "hedge": 150.0}, r"controllers\[0\].hedge = 150.0 rad/s with campaign.dt"),
        ({**PID, "hedge": "soft"}, r"controllers\[0\].hedge = 'soft'"),
        ({**PID, "hedge": 0.0}, r"controllers\[0\].hedge = 0"),
    ):
        with pytest.raises(CampaignError, match=match):
            campaign_from_dict(_panda_campaign({"preset": "faithful"}, [bad])).check()
    ok = campaign_from_dict(_panda_campaign({"preset": "faithful"}, [{**PID, "hedge": 100.0}]))
    ok.check()  # w dt = 0.1: the largest bandwidth allowed


def test_an_engine_is_named_per_robot_and_checked():
    d = _panda_campaign({}, [PID])
    d["robots"][0]["engine"] = "mujoco"
    assert campaign_from_dict(d).scenarios()[0].scenario().engine == "mujoco"
    d["robots"][0]["engine"] = "bullet"
    with pytest.raises(CampaignError, match=r"robots\[0\].engine = 'bullet'.*pinocchio, mujoco"):
        campaign_from_dict(d)


def test_the_judging_window_follows_the_reference():
    fade = reference_of("panda", 7)
    assert isinstance(fade, FadeOut)
    assert window_of(fade, DURATION, ev.HEALTHY_FROM) == ev.WINDOW
    path = MinimumJerkPath(PANDA_WAYPOINTS, 2.0)
    w = window_of(path, 10.0, 0.5)
    assert w.move_until == path.duration and w.rest_from == path.duration + REST_AFTER
    # a path still moving at the end of the run: judged to the end, never at rest
    w = window_of(path, path.duration - 1.0, 0.5)
    assert w.move_until == path.duration - 1.0 and w.rest_from is None
    w = window_of(Sinusoid.paper(), 15.0, 0.5)
    assert w == Window(0.5, 15.0, None)


def _run(t, z, zd, *, tau=None, lim=10.0, states=None, saturated=None):
    n = z.shape[1]
    tau = np.zeros_like(z) if tau is None else tau
    return SimpleNamespace(
        t=t,
        z=z,
        z_dot=zd,
        v=zd,
        dt=float(t[1] - t[0]),
        robot=SimpleNamespace(effort_limit=np.full(n, lim)),
        safety=None,
        stopped=False,
        extras={},
        tau_cmd=tau,
        tau_applied=tau,
        saturated=np.zeros(z.shape, bool) if saturated is None else saturated,
        controller_states=states or {},
        chattering_index=lambda: np.zeros(n),
        control_energy=lambda: np.zeros(n),
    )


def test_the_row_metrics_are_computed_on_the_true_error_as_defined():
    t = np.arange(0.0, 6.0 + 1e-9, 1e-3)
    z = np.zeros((t.size, 2))
    z[:, 0] = 0.001
    z[(t >= 2.0) & (t < 3.0), 1] = 0.04  # out of the band for 1 s after the onset
    sat = np.zeros(z.shape, bool)
    sat[:600, 1] = True  # a tenth of the periods
    xi = np.ones((t.size, 2))
    xi[-1] = (1.0, 1.8)
    row = judge(
        _run(t, z, np.zeros_like(z), saturated=sat, states={"xi_hat": xi}),
        Window(0.5, 5.0, 5.5),
        onset=2.0,
        fault=(1, "loss_of_effectiveness", 0.5),
    )
    assert row["status"] == "ok" and row["recovered"]
    assert row["recover_time"] == pytest.approx(1.0, abs=2e-3)
    assert row["worst_before"] == pytest.approx(0.001)  # from 0.5 s to the onset
    assert row["worst_motion"] == pytest.approx(0.04)
    w = (t >= 2.0) & (t <= 5.0)
    zm = np.abs(z[w]).max(axis=1)
    assert row["rms_motion"] == pytest.approx(math.sqrt(np.mean(zm**2)), rel=1e-12)
    assert row["saturated"] == pytest.approx(600 / t.size)
    assert (row["xi_hat_end"], row["xi_true"]) == (1.8, 2.0)
    assert row["xi_error"] == pytest.approx(-0.2)
    # held out of the band until 4.6 s: less than min_hold = 0.5 s before the motion ends
    z[(t >= 2.0) & (t < 4.6), 1] = 0.04
    late = judge(_run(t, z, np.zeros_like(z)), Window(0.5, 5.0, 5.5), onset=2.0)
    assert not late["recovered"] and late["recover_time"] == math.inf
    assert judge(
        _run(t, z, np.zeros_like(z)),
        Window(0.5, 5.0, 5.5),
        onset=2.0,
        judging=Judging(min_hold=0.3),
    )["recovered"]


def test_a_tracking_error_past_the_bound_is_diverged_whatever_the_speed():
    t = np.arange(0.0, 3.0 + 1e-9, 1e-3)
    z = np.zeros((t.size, 1))
    z[t > 2.0, 0] = 1.5
    row = judge(_run(t, z, np.zeros_like(z)), Window(0.5, 3.0))
    assert row["status"] == "diverged" and "1.5 rad > 1 rad" in row["error"]
    assert row["worst_motion"] == 1.0 and not row["recovered"]


def test_judging_refuses_bad_bands_naming_them():
    with pytest.raises(Exception, match="speed_band"):
        Judging(speed_band=0.0)
    with pytest.raises(Exception, match="position_band"):
        Judging(position_band=math.nan)


def test_a_campaign_row_has_the_one_schema_and_judges_a_faithful_run(tmp_path):
    """A faulted faithful run: its row has every column, status and feasibility."""
    c = campaign_from_dict(
        _panda_campaign(
            {"preset": "faithful"},
            [PID],
            joints=["panda_joint4"],
            factors=[0.6],
            onsets=[2.0],
        )
    )
    row = run_scenario(c.scenarios()[0])
    assert set(ROW_COLUMNS) <= set(row) and set(METRICS) <= set(row)
    assert row["status"] == "ok", row["error"]
    assert row["feasible"] is True and row["why"] == ""
    assert row["self_limited"] >= 0.0 and row["filter_active"] >= 0.0
    assert math.isfinite(row["rms_before"]) and row["rms_motion"] < 0.05
    assert row["max_rate"] < 1000.0  # the rate bound keeps it under the reflex


def test_a_benchmark_row_has_the_one_schema():
    case = cases("two_link", "ideal", "train")[1]
    row = ev.run_case(("CTC-PD", {}, case))
    assert set(METRICS) <= set(row)
    assert set(ROW_COLUMNS) - set(row) <= {
        "scenario",
        "reference",
        "fault_kind",
        "fault_joint",
        "duration",
        "dt",
    }


def test_a_fault_too_late_to_recover_while_moving_is_refused_before_any_run():
    """The path's last waypoint is at 6 s and min_hold is 0.5 s: an onset at 5.8 s cannot."""
    d = _panda_campaign({}, [PID], joints=["panda_joint2"], factors=[0.5], onsets=[5.8])
    d["campaign"]["min_hold"] = 0.5
    late = r"faults.onsets\[0\] = 5.8 s; its reference moves until 6 s"
    with pytest.raises(CampaignError, match=late):
        campaign_from_dict(d).check()
    d["faults"]["onsets"] = [5.5]
    campaign_from_dict(d).check()
    d["faults"] = {"healthy": True}
    d["campaign"]["healthy_from"] = 5.9
    with pytest.raises(CampaignError, match=r"healthy_from = 5.9.*at most 5.5 s"):
        campaign_from_dict(d).check()
    # with the default min_hold (a short trial plan) it is a warning, and the plan runs
    del d["campaign"]["min_hold"]
    d["campaign"]["healthy_from"] = 0.5
    d["faults"] = {"joints": ["panda_joint2"], "factors": [0.5], "onsets": [5.5]}
    with pytest.warns(UserWarning, match=r"faults.onsets\[0\] = 5.5 s.*run as given"):
        campaign_from_dict(d).check()


@pytest.mark.parametrize("name", ["campaign_two_link", "campaign_panda", "campaign_faithful"])
def test_every_example_campaign_is_a_valid_plan(name):
    from pathlib import Path

    from ftc_pin.studies.campaign.toml import load_campaign

    root = Path(__file__).resolve().parents[1]
    c = load_campaign(root / "examples" / f"{name}.toml")
    c.check()  # every robot loads, every controller builds, every fault can be judged
    assert c.scenarios()


def _two_link(**campaign) -> dict:
    return {
        "campaign": {"name": "tl", "duration": 3.0, "dt": 1e-3, "min_hold": 0.5, **campaign},
        "robots": [{"source": "two_link", "gravity": 9.8, "reference": {"kind": "paper"}}],
        "controllers": [{"name": "CTC-PD", "kind": "computed_torque", "gains": "two_link"}],
        "faults": {"joints": ["joint2"], "factors": [0.5], "onsets": [1.0]},
    }


def test_min_hold_zero_is_a_valid_judging_and_gives_rows():
    c = campaign_from_dict(_two_link(min_hold=0.0))
    row = run_scenario(c.scenarios()[0])
    assert row["status"] == "ok", row["error"]
    assert Judging(min_hold=0.0).min_hold == 0.0
    with pytest.raises(Exception, match="min_hold"):
        Judging(min_hold=-0.1)


def test_the_panda_friction_is_refused_on_another_arm_naming_the_key():
    d = _two_link()
    d["robots"][0]["plant"] = {"preset": "franka_like", "friction": "panda"}
    with pytest.raises(CampaignError, match=r"plant.friction = 'panda'.*7 joints; this arm has 2"):
        campaign_from_dict(d).check()


def test_the_plant_column_tells_plants_apart():
    a = _panda_campaign({"preset": "faithful", "spread": 1000, "seed": 31}, [PID])
    b = _panda_campaign({"preset": "faithful", "friction": "none"}, [PID])
    la = campaign_from_dict(a).scenarios()[0].params()["plant"]
    lb = campaign_from_dict(b).scenarios()[0].params()["plant"]
    assert la == "faithful, spread 1000, Panda friction, seed 31"
    assert lb == "faithful"


def test_a_late_random_onset_range_is_named_in_the_error():
    d = _two_link()
    d["faults"] = {"joints": ["joint2"], "random": {"count": 3, "onset": [0.5, 2.8]}}
    with pytest.raises(CampaignError, match=r"faults.random.onset = \[0.5, 2.8\] s.*some of"):
        campaign_from_dict(d).check()
    d["faults"]["random"]["onset"] = [0.5, 2.4]
    campaign_from_dict(d).check()


def test_the_cli_prints_a_plan_warning_as_one_line(tmp_path, capsys):
    """With the default min_hold (1 s) a 1 s run cannot recover: one warning line."""
    from ftc_pin.cli import main

    plan = tmp_path / "p.toml"
    plan.write_text(
        '[campaign]\nname = "tl"\nduration = 1.0\ndt = 1e-3\n'
        '[[robots]]\nsource = "two_link"\ngravity = 9.8\nreference = { kind = "paper" }\n'
        '[[controllers]]\nname = "CTC-PD"\nkind = "computed_torque"\ngains = "two_link"\n'
        '[faults]\njoints = ["joint2"]\nfactors = [0.5]\nonsets = [0.3]\n'
    )
    main(["campaign", str(plan), "--out", str(tmp_path / "o"), "--workers", "1"])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if "cannot be recovered" in ln]
    assert len(lines) == 1 and lines[0].startswith("ftc-pin: warning: campaign 'tl'"), err
    assert "UserWarning" not in err


def test_the_report_counts_aborted_and_infeasible_runs_apart():
    import pandas as pd

    from ftc_pin.studies.campaign.report import summarize

    base = dict(robot="r", plant="p", controller="c", fault_kind="loss_of_effectiveness")
    rows = [
        {**base, "feasible": True, "status": "ok", "recovered": True, "recover_time": 0.2},
        {**base, "feasible": True, "status": "aborted", "recovered": False},
        {**base, "feasible": False, "status": "ok", "recovered": False},
        {**base, "fault_kind": "none", "feasible": True, "status": "ok", "recovered": True},
    ]
    for r in rows:
        r.setdefault("recover_time", math.inf)
        r.update(rms_motion=0.01 if r["status"] == "ok" else 1.0, peak_effort=0.5)
        r.update(worst_motion=r["rms_motion"], xi_error=math.nan)
    s = summarize(pd.DataFrame(rows)).iloc[0]
    assert (s["faulted runs"], s["recoverable"], s["infeasible"]) == (3, 2, 1)
    assert (s["recovered"], s["recovery rate"], s["aborted"]) == (1, 0.5, 1)
    assert s["diverged or failed"] == 0 and s["healthy recovered"] == 1
    # the aborted run counts in the median and the worst case, at the 1 rad bound
    assert s["median RMS while moving [rad]"] == pytest.approx(0.505)
    assert s["worst error while moving [rad]"] == 1.0


def test_the_plant_builder_refuses_what_it_cannot_build_naming_it():
    from ftc_pin import load_robot
    from ftc_pin.exceptions import GainError
    from ftc_pin.studies.rigs import FAITHFUL_LATENCY, build_rig, true_arm

    arm = load_robot("two_link")
    with pytest.raises(GainError, match=r"plant.*'realistic'.*one of ideal, franka_like"):
        build_rig(arm, "realistic", 1e-3)
    with pytest.raises(GainError, match=r"dt.*0.0001.*1 kHz"):
        build_rig(arm, "faithful", 1e-4)
    with pytest.raises(GainError, match=r"dt.*franka_like preset's control period 0.001 s"):
        build_rig(arm, "franka_like", 1e-4)
    assert true_arm(arm) is arm  # no payload, no spread: the model itself
    ideal = build_rig(arm, "ideal", 1e-3)
    assert (ideal.plant, ideal.safety, ideal.robot_gravity, ideal.latency) == (arm, None, False, 0)
    rig = build_rig(arm, "faithful_limited", 1e-3, seed=3)
    assert rig.safety.torque_rate == "limit" and rig.robot_gravity
    assert rig.latency == FAITHFUL_LATENCY
    assert rig.sensors.seed == 3


def test_a_path_faster_than_the_speed_limits_on_the_robots_rules_is_warned_of():
    from ftc_pin.studies.campaign.validate import PlanWarning

    d = _panda_campaign({"preset": "faithful"}, [PID])
    d["robots"][0]["reference"]["segment"] = 0.6
    d["campaign"]["duration"] = 3.0
    with pytest.warns(
        PlanWarning, match=r"asks \S+ rad/s of .panda_joint\d., and the robot.s speed rule"
    ):
        campaign_from_dict(d).check()
    d["robots"][0]["plant"] = {"preset": "franka_like"}  # no robot rules: no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error", PlanWarning)
        campaign_from_dict(d).check()
    d["robots"][0]["plant"] = {"preset": "faithful"}
    d["robots"][0]["reference"]["segment"] = 2.0  # the example's path is within the limits
    d["campaign"]["duration"] = 7.0
    with warnings.catch_warnings():
        warnings.simplefilter("error", PlanWarning)
        campaign_from_dict(d).check()
