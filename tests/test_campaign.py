"""Campaigns: local pool and Dask give the same table; failures are rows; resume; TOML errors."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time

import numpy as np
import pandas as pd
import pytest

from ftc_pin import CampaignError
from ftc_pin.studies.campaign import (
    campaign_from_dict,
    load_campaign,
    report,
    run_campaign,
    run_scenario,
)

PLAN = textwrap.dedent(
    """
    [campaign]
    name = "small"
    duration = 2.0
    dt = 1e-3
    seed = 3

    [[robots]]
    source = "two_link"
    gravity = 9.8
    reference = { kind = "paper" }
    start_on_reference = true

    [[controllers]]
    name = "CTC-PD"
    kind = "computed_torque"
    gains = "two_link"

    [[controllers]]
    name = "DSMC per joint"
    kind = "adaptive_dsmc"
    gains = "panda_1khz"
    options = { law = "per_joint", boundary_layer = "auto" }

    [faults]
    kind = "loss_of_effectiveness"
    joints = ["joint1", "joint2"]
    factors = [0.3, 1.0]
    onsets = [0.5]
    random = { count = 1, factor = [0.2, 0.9], onset = [0.4, 0.8] }

    [disturbance]
    kind = "sinusoidal_velocity"
    amplitude = 0.2
    """
)

COMPARE = [
    "scenario",
    "controller",
    "fault_joint",
    "factor",
    "onset",
    "status",
    "recovered",
    "recover_time",
    "rms_motion",
    "worst_motion",
    "peak_effort",
    "energy",
]


@pytest.fixture
def plan(tmp_path):
    p = tmp_path / "plan.toml"
    p.write_text(PLAN)
    return p


def test_expansion_is_stable_and_seeded(plan):
    c = load_campaign(plan)
    specs = c.scenarios()
    assert len(specs) == 2 * (2 * 2 + 1)
    assert [s.id for s in specs] == [s.id for s in load_campaign(plan).scenarios()]
    assert len({s.id for s in specs}) == len(specs)


def test_local_pool_and_dask_local_cluster_give_identical_tables(plan, tmp_path):
    from dask.distributed import LocalCluster

    c = load_campaign(plan)
    local = run_campaign(c, tmp_path / "local", workers=2, progress=False)
    assert len(local.computed) == 10 and not local.reused
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        dask = run_campaign(
            c, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False
        )
    assert len(dask.computed) == 10
    pd.testing.assert_frame_equal(local.table[COMPARE], dask.table[COMPARE])
    assert (tmp_path / "local" / "results.parquet").exists()
    back = pd.read_parquet(tmp_path / "local" / "results.parquet")
    assert len(back) == 10 and set(COMPARE) <= set(back.columns)
    # the per-joint DSMC recovers the factor-0.3 faults that CTC-PD does not
    t = local.table
    hard = t[(t["factor"] == 0.3)]
    assert (
        hard[hard["controller"] == "DSMC per joint"]["rms_motion"].max()
        < hard[hard["controller"] == "CTC-PD"]["rms_motion"].min()
    )
    files = report(tmp_path / "local")
    assert any(p.name.startswith("recovery_vs_factor") for p in files)
    assert "recovery rate" in (tmp_path / "local" / "summary.md").read_text()


def test_diverging_scenario_is_a_failed_row_and_others_complete(tmp_path):
    c = campaign_from_dict(
        {
            "campaign": {"name": "div", "duration": 1.0, "dt": 1e-3},
            "robots": [{"source": "two_link", "gravity": 9.8, "reference": {"kind": "paper"}}],
            "controllers": [
                # huge fixed switching gain at 1 kHz: spins up into divergence
                {"name": "wild", "kind": "sliding_mode", "gains": {"l": 3.0, "k": 1e6}},
                {"name": "CTC-PD", "kind": "computed_torque", "gains": "two_link"},
            ],
            "faults": {"joints": ["joint2"], "factors": [0.5], "onsets": [0.5]},
        }
    )
    res = run_campaign(c, tmp_path / "div", workers=2, progress=False)
    t = res.table.set_index("controller")
    assert t.loc["wild", "status"] == "diverged"
    assert "diverged at t =" in t.loc["wild", "error"]
    assert t.loc["CTC-PD", "status"] == "ok" and np.isfinite(t.loc["CTC-PD", "rms_motion"])
    assert res.failed == 0


@pytest.mark.parametrize(
    "controller, match",
    [
        ({"kind": "computed_torque", "gains": {"kp": -1.0, "kd": 1.0}}, r"'bad'.*kp = -1.0"),
        (
            {"kind": "computed_torque", "gains": "two_lnk"},
            r"'bad'.*one of 'for_robot', 'two_link', 'panda'",
        ),
        ({"kind": "computed_torque", "gains": {"kp": 1.0, "kq": 1.0}}, r"gains.kq"),
        ({"kind": "adaptive_dsmc", "gains": "paper", "options": {"lw": 1}}, r"options.lw"),
    ],
)
def test_configuration_errors_are_found_before_any_run(tmp_path, controller, match):
    with pytest.raises(CampaignError, match=match):
        campaign_from_dict(
            {
                "campaign": {"name": "bad", "duration": 1.0, "dt": 1e-3},
                "robots": [{"source": "two_link", "reference": {"kind": "paper"}}],
                "controllers": [{"name": "bad", **controller}],
                "faults": {"joints": ["joint2"], "factors": [0.5], "onsets": [0.5]},
            }
        )


@pytest.mark.parametrize(
    "robot, faults, match",
    [
        ({"source": "no_such_arm"}, {"joints": ["joint2"]}, r"robot 'no_such_arm'"),
        ({"source": "two_link"}, {"joints": ["joint9"]}, r"no joint 'joint9'.*joint1, joint2"),
    ],
)
def test_plan_is_checked_as_a_whole_before_any_run(tmp_path, robot, faults, match):
    c = campaign_from_dict(
        {
            "campaign": {"name": "bad", "duration": 1.0, "dt": 1e-3},
            "robots": [{**robot, "reference": {"kind": "paper"}}],
            "controllers": [{"name": "pd", "kind": "computed_torque", "gains": "two_link"}],
            "faults": {**faults, "factors": [0.5], "onsets": [0.5]},
        }
    )
    with pytest.raises(CampaignError, match=match):
        run_campaign(c, tmp_path / "bad", workers=1, progress=False)
    assert not (tmp_path / "bad" / "rows").exists()


@pytest.mark.parametrize(
    "key, value, match",
    [
        ("duration", "abc", r"campaign.duration = 'abc'; expected a number"),
        ("dt", -1.0, r"campaign.dt = -1.0; expected a number > 0"),
    ],
)
def test_bad_numbers_name_the_key(key, value, match):
    head = {"name": "x", "duration": 1.0, "dt": 1e-3, key: value}
    with pytest.raises(CampaignError, match=match):
        campaign_from_dict(
            {
                "campaign": head,
                "robots": [{"source": "two_link"}],
                "controllers": [{"name": "pd", "kind": "computed_torque", "gains": "two_link"}],
                "faults": {"joints": ["joint2"], "factors": [0.5], "onsets": [0.5]},
            }
        )


def test_bad_row_files_are_quarantined_and_recomputed(plan, tmp_path):
    out = tmp_path / "q"
    res = run_campaign(load_campaign(plan), out, workers=1, progress=False)
    files = sorted((out / "rows").glob("*.json"))
    files[0].write_text("")  # truncated
    files[1].write_text("{}")  # valid JSON, not a row
    with pytest.warns(UserWarning, match="bad campaign row"):
        again = run_campaign(load_campaign(plan), out, workers=1, progress=False)
    assert sorted(again.computed) == sorted(p.stem for p in files[:2])
    assert len(again.table) == len(res.table) == 10
    assert not again.table[["status", "recovered"]].isna().any().any()
    assert sorted(p.name for p in (out / "rows" / "bad").iterdir()) == sorted(
        p.name for p in files[:2]
    )


def test_killed_campaign_resumes_without_recomputing(plan, tmp_path):
    out = tmp_path / "resume"
    code = (
        "from ftc_pin.studies.campaign import load_campaign, run_campaign\n"
        "if __name__ == '__main__':\n"
        f"    run_campaign(load_campaign({str(plan)!r}), {str(out)!r}, workers=1,"
        " progress=False)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code])
    rows = out / "rows"
    deadline = time.time() + 120
    while time.time() < deadline and len(list(rows.glob("*.json"))) < 3:
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    before = {p.stem for p in rows.glob("*.json")}
    assert 3 <= len(before) < 10, "the kill should land mid-campaign"
    res = run_campaign(load_campaign(plan), out, workers=2, progress=False)
    assert set(res.reused) == before
    assert set(res.computed).isdisjoint(before)
    assert len(res.computed) + len(res.reused) == 10 and len(res.table) == 10


def test_run_scenario_keeps_series_on_request(plan, tmp_path):
    spec = load_campaign(plan).scenarios(keep_series=True)[1]
    row = run_scenario(spec, str(tmp_path))
    assert row["status"] == "ok"
    data = np.load(tmp_path / f"{spec.id}.npz")
    assert data["q"].shape == (2001, 2)


@pytest.mark.parametrize(
    "edit, match",
    [
        (("[campaign]", "[campaign]\nspeed = 3"), r"plan.toml: unknown key campaign.'speed'"),
        (("factors =", "factorz ="), r"plan.toml: unknown key faults.'factorz'"),
        (('kind = "computed_torque"', 'kind = "pid"'), r"controller 'CTC-PD' has kind = 'pid'"),
        (("duration = 2.0", "duration = "), r"plan.toml: not valid TOML: .*line \d+"),
        (
            ('reference = { kind = "paper" }', 'reference = { kind = "circle" }'),
            r"reference kind = 'circle'",
        ),
    ],
)
def test_malformed_toml_names_key_and_file(plan, edit, match):
    plan.write_text(PLAN.replace(*edit, 1))
    with pytest.raises(CampaignError, match=match):
        load_campaign(plan)


def test_campaign_cli(plan, tmp_path, capsys):
    from ftc_pin.cli import main

    out = tmp_path / "cli"
    assert main(["campaign", str(plan), "--out", str(out), "--workers", "2"]) == 0
    text = capsys.readouterr().out
    assert "10 scenarios computed, 0 reused" in text and "recovery rate" in text
    assert main(["campaign", str(plan), "--out", str(out)]) == 0
    assert "0 scenarios computed, 10 reused" in capsys.readouterr().out
    assert main(["campaign", "report", str(out)]) == 0
    assert main(["campaign", str(tmp_path / "missing.toml")]) == 2
    assert "cannot read the campaign file" in capsys.readouterr().err


def test_several_fault_kinds_expand_into_the_grid(plan, tmp_path):
    text = PLAN.replace(
        'kind = "loss_of_effectiveness"', 'kind = ["loss_of_effectiveness", "bias"]'
    )
    text = text.replace("random = { count = 1, factor = [0.2, 0.9], onset = [0.4, 0.8] }", "")
    p = tmp_path / "kinds.toml"
    p.write_text(text)
    c = load_campaign(p)
    specs = c.scenarios()
    assert len(specs) == 2 * 2 * 2 * 2  # controllers x kinds x joints x factors
    assert {s.fault_kind for s in specs} == {"loss_of_effectiveness", "bias"}
    row = run_scenario(next(s for s in specs if s.fault_kind == "bias"))
    assert row["status"] == "ok" and row["fault_kind"] == "bias"
    p.write_text(text.replace('"bias"', '"melted"'))
    with pytest.raises(CampaignError, match="faults.kind = 'melted'"):
        load_campaign(p)
