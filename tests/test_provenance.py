"""Stored results prove where they come from: edited, foreign and stale records are set apart.

Issue 19, items 1 and 2: a campaign row edited by hand, a row of another campaign
copied in, a row computed by other code, and the benchmark's rows, trials and presets.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import textwrap
import warnings

import pandas as pd
import pytest

from ftc_pin import CampaignError, FtcPinError
from ftc_pin.studies import provenance
from ftc_pin.studies.benchmark import command as bench_command
from ftc_pin.studies.benchmark.tune import _stored_trials, tuning_plan
from ftc_pin.studies.campaign import load_campaign, report, run_campaign
from ftc_pin.studies.campaign.storage import load_plan
from ftc_pin.studies.provenance import code_identity, digest, seal, why_not_current

PLAN = textwrap.dedent(
    """
    [campaign]
    name = "tiny"
    duration = 1.0
    dt = 1e-3

    [[robots]]
    source = "two_link"
    gravity = 9.8
    reference = { kind = "paper" }
    start_on_reference = true

    [[controllers]]
    name = "CTC-PD"
    kind = "computed_torque"
    gains = "two_link"

    [faults]
    kind = "loss_of_effectiveness"
    joints = ["joint2"]
    factors = [0.05, 1.0]
    onsets = [0.3]
    """
)


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    """A finished two-scenario campaign (copied by each test that alters it)."""
    root = tmp_path_factory.mktemp("prov")
    plan = root / "tiny.toml"
    plan.write_text(PLAN)
    res = run_campaign(load_campaign(plan), root / "out", workers=1, progress=False)
    assert len(res.computed) == 2
    return plan, root / "out", res


def _copy(done, tmp_path):
    plan, out, res = done
    dest = tmp_path / "out"
    shutil.copytree(out, dest)
    return plan, dest, res


def _rows(out):
    return {p.stem: p for p in sorted((out / "rows").glob("*.json"))}


def _reseal(data: dict) -> dict:
    """What an editor who knows the digest function would write."""
    data = {k: v for k, v in data.items() if k != "record_digest"}
    data["record_digest"] = digest(data)
    return data


# ------------------------------------------------------------------ the mechanism
def test_digest_is_canonical_and_sealed_records_check():
    assert digest({"a": (1, 2.0), "b": float("nan")}) == digest({"b": None, "a": [1, 2.0]})
    assert digest({"a": 1}) != digest({"a": 2})
    rec = seal({"x": 1.5, "y": float("inf")}, "plan")
    assert why_not_current(rec, "plan") is None
    assert json.loads(json.dumps(rec))["record_digest"] == rec["record_digest"]
    assert why_not_current({**rec, "x": 2.0}, "plan").kind == "edited"
    assert why_not_current(rec, "other").kind == "foreign"
    assert why_not_current({"x": 1.5}, "plan").kind == "unsealed"
    stale = _reseal({**rec, "code_digest": "0" * 64})
    assert why_not_current(stale, "plan").kind == "stale"


def test_code_identity_covers_every_source_file():
    version, code = code_identity()
    assert version == __import__("ftc_pin").__version__
    assert len(code) == 64
    # a fresh interpreter on the same tree computes the same digest
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            "from ftc_pin.studies.provenance import code_identity as c;print(c()[1])",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.stdout.strip() == code


def test_code_identity_covers_the_dependency_versions(monkeypatch):
    _, code = code_identity()
    monkeypatch.setattr(provenance, "_dependency_versions", lambda: "pin==0.0")
    code_identity.cache_clear()
    try:
        assert code_identity()[1] != code
    finally:
        monkeypatch.undo()
        code_identity.cache_clear()
    assert code_identity()[1] == code


def test_tune_refuses_a_seed_numpy_cannot_take(capsys):
    from ftc_pin.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["tune", "--robots", "two_link", "--seed", "-1"])
    assert exc.value.code == 2
    assert "expected a seed in [0, 2**32 - 1]" in capsys.readouterr().err


# ------------------------------------------------------------------ campaign rows
def test_an_edited_row_is_set_apart_and_recomputed(done, tmp_path):
    plan, out, res = _copy(done, tmp_path)
    truth = res.table.set_index("scenario")
    hard = truth.index[truth["factor"] == 0.05][0]
    path = _rows(out)[hard]
    data = json.loads(path.read_text())
    assert data["recovered"] is False, "the 5 % loss should not be recovered in 0.7 s"
    data.update(recovered=True, fault_tolerance_time=0.001)
    path.write_text(json.dumps(data))
    with pytest.warns(UserWarning, match=r"edited after the run.*moved to rows/bad/"):
        again = run_campaign(load_campaign(plan), out, workers=1, progress=False)
    assert again.computed == [hard]
    assert (out / "rows" / "bad" / path.name).exists()
    t = again.table.set_index("scenario")
    assert not bool(t.loc[hard, "recovered"])
    csv = pd.read_csv(out / "results.csv").set_index("scenario")
    assert not bool(csv.loc[hard, "recovered"])


def test_a_row_whose_columns_do_not_match_its_id_is_refused(done, tmp_path):
    plan, out, res = _copy(done, tmp_path)
    sid, path = next(iter(_rows(out).items()))
    data = json.loads(path.read_text())
    data["controller"] = "HACKED"
    path.write_text(json.dumps(_reseal(data)))  # the digest matches the edited contents
    with pytest.warns(UserWarning, match=r"its controller = 'HACKED' is not the plan's 'CTC-PD'"):
        again = run_campaign(load_campaign(plan), out, workers=1, progress=False)
    assert again.computed == [sid]
    assert "HACKED" not in set(pd.read_csv(out / "results.csv")["controller"])


def test_a_row_computed_by_other_code_is_stale_and_recomputed(done, tmp_path):
    plan, out, res = _copy(done, tmp_path)
    sid, path = next(iter(_rows(out).items()))
    data = json.loads(path.read_text())
    path.write_text(json.dumps(_reseal({**data, "code_version": "0.2.0", "code_digest": "0"})))
    with pytest.warns(UserWarning, match=r"computed by ftc_pin 0.2.0, not .*rows/stale/"):
        again = run_campaign(load_campaign(plan), out, workers=1, progress=False)
    assert again.computed == [sid] and len(again.reused) == 1
    assert (out / "rows" / "stale" / path.name).exists()


def test_a_row_of_an_older_ftc_pin_without_provenance_is_recomputed(done, tmp_path):
    plan, out, res = _copy(done, tmp_path)
    sid, path = next(iter(_rows(out).items()))
    data = json.loads(path.read_text())
    for k in provenance.PROVENANCE_KEYS:
        data.pop(k)
    path.write_text(json.dumps(data))
    with pytest.warns(UserWarning, match=r"has no plan_digest"):
        again = run_campaign(load_campaign(plan), out, workers=1, progress=False)
    assert again.computed == [sid]


def test_campaign_report_counts_only_the_plans_rows(done, tmp_path):
    """A genuine row of another campaign copied into rows/ is not counted by the report."""
    plan, out, res = _copy(done, tmp_path)
    other_plan = tmp_path / "other.toml"
    other_plan.write_text(PLAN.replace('"tiny"', '"other"').replace("[0.05, 1.0]", "[0.5]"))
    other = run_campaign(load_campaign(other_plan), tmp_path / "o2", workers=1, progress=False)
    (foreign,) = other.computed
    shutil.copy(tmp_path / "o2" / "rows" / f"{foreign}.json", out / "rows")
    with pytest.warns(UserWarning, match=r"1 row file\(s\) of scenarios that are not in this plan"):
        report(out, figures=False)
    _, plan_digest = load_plan(out)
    assert (
        "Computed from 2 of the plan's 2 rows, every one sealed by ftc_pin"
        in (out / "summary.md").read_text()
    )
    assert f"for plan {plan_digest[:12]}" in (out / "summary.md").read_text()
    summary = pd.read_csv(out / "summary.csv")
    expected = res.summary()
    assert summary["faulted runs"].tolist() == expected["faulted runs"].tolist() == [2]
    assert summary["recovery rate"].tolist() == pytest.approx(expected["recovery rate"].tolist())
    assert foreign not in set(pd.read_csv(out / "results.csv")["scenario"])


def test_campaign_command_and_report_agree(done, tmp_path):
    """The CLI's summary and ``campaign report``'s are the same table."""
    plan, out, _ = _copy(done, tmp_path)
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "ftc_pin.cli",
            "campaign",
            str(plan),
            "--out",
            str(out),
            "--workers",
            "1",
        ],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    assert "0 scenarios computed, 2 reused" in run.stdout
    rep = subprocess.run(
        [sys.executable, "-m", "ftc_pin.cli", "campaign", "report", str(out)],
        capture_output=True,
        text=True,
    )
    assert rep.returncode == 0, rep.stderr
    md = (out / "summary.md").read_text().splitlines()
    row = next(line for line in md if "CTC-PD" in line).split("|")
    cmd_line = next(line for line in run.stdout.splitlines() if "CTC-PD" in line).split()
    assert row[4].strip() == "2" and "2" in cmd_line  # faulted runs
    assert float(row[8]) == pytest.approx(float(cmd_line[cmd_line.index("CTC-PD") + 5]))


def test_report_refuses_an_edited_plan(done, tmp_path):
    _, out, _ = _copy(done, tmp_path)
    doc = json.loads((out / "campaign.json").read_text())
    sid = next(iter(doc["scenarios"]))
    doc["scenarios"]["f" * 16] = doc["scenarios"][sid]
    (out / "campaign.json").write_text(json.dumps(doc))
    with pytest.raises(CampaignError, match=r"campaign.json: its contents do not match"):
        report(out, figures=False)
    (out / "campaign.json").unlink()
    with pytest.raises(CampaignError, match=r"no campaign plan here"):
        load_plan(out)


def test_report_does_not_count_stale_rows(done, tmp_path):
    _, out, _ = _copy(done, tmp_path)
    sid, path = next(iter(_rows(out).items()))
    data = json.loads(path.read_text())
    path.write_text(json.dumps(_reseal({**data, "code_digest": "0" * 64})))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        report(out, figures=False)
    text = " ".join(str(w.message) for w in caught)
    assert "other code" in text and "1 of the plan's 2 scenarios have no current row" in text
    assert path.exists(), "the report reads; it does not move files"
    assert pd.read_csv(out / "summary.csv")["faulted runs"].tolist() == [1]


# ------------------------------------------------------------------ the benchmark
def _args(**kw):
    base = dict(
        robots=["two_link"],
        untuned_robots=None,
        plants=["ideal"],
        controllers=None,
        transfer_plants=[],
        untuned=False,
        no_fragile=False,
    )
    base.update(kw)
    return argparse.Namespace(**base)


def test_benchmark_held_out_rows_prove_where_they_come_from(tmp_path):
    presets = {"presets": [{"robot": "two_link", "plant": "ideal", "controller": "x"}]}
    plan = bench_command._held_out_plan(_args(), presets)
    rows = [{"robot": "two_link", "plant": "ideal", "controller": "x", "recovered": True}]
    bench_command._write_held_out(tmp_path, rows, plan)
    bench_command._check_held_out(tmp_path, plan)  # current: accepted
    with pytest.raises(FtcPinError, match=r"computed for another plan.*rerun without"):
        bench_command._check_held_out(
            tmp_path, bench_command._held_out_plan(_args(plants=["faithful"]), presets)
        )
    csv = tmp_path / "held_out.csv"
    csv.write_text(csv.read_text().replace("True", "False"))
    with pytest.raises(FtcPinError, match=r"held_out.csv: edited after it was computed"):
        bench_command._check_held_out(tmp_path, plan)
    (tmp_path / "held_out.json").unlink()
    with pytest.raises(FtcPinError, match=r"held_out.json: missing"):
        bench_command._check_held_out(tmp_path, plan)


def test_benchmark_presets_of_another_tuning_are_set_apart(tmp_path, capsys):
    path = tmp_path / "presets.json"
    plan = tuning_plan(["two_link"], ["ideal"], ["CTC-PD"], 16, 0)
    path.write_text(json.dumps(seal({"presets": []}, plan)))
    assert bench_command._presets_current(path, plan)
    other = tuning_plan(["two_link"], ["ideal"], ["CTC-PD"], 32, 0)
    assert not bench_command._presets_current(path, other)
    assert "computed for another plan" in capsys.readouterr().err
    assert not path.exists() and (tmp_path / "presets.json.stale").exists()


def test_tuning_trials_that_are_not_current_are_set_apart(tmp_path):
    plan = "p"
    good = seal({"number": 0, "params": {"a": 1.0}, "cost": 0.5}, plan)
    (tmp_path / "000.json").write_text(json.dumps(good))
    (tmp_path / "001.json").write_text(json.dumps({**good, "cost": 0.0}))  # edited
    (tmp_path / "002.json").write_text(json.dumps(seal({**good, "number": 2}, "other")))
    (tmp_path / "003.json").write_text("{")
    with pytest.warns(UserWarning) as caught:
        done = _stored_trials(tmp_path, plan)
    assert [r["number"] for r in done] == [0]
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "000.json",
        "001.bad",
        "002.foreign",
        "003.bad",
    ]
    assert len(caught) == 3
