"""A campaign plan is validated as a whole before the first run (issue 19).

Every bad value is a :class:`~ftc_pin.CampaignError` naming the file once, the
key, the value and what was expected; nothing here runs a simulation.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import pytest

from ftc_pin import CampaignError
from ftc_pin.cli import main
from ftc_pin.studies import campaign as campaign_pkg
from ftc_pin.studies.campaign import load_campaign
from ftc_pin.studies.campaign.spec import MAX_SCENARIOS, CampaignEstimate

ROOT = Path(__file__).resolve().parents[1]

PLAN = """\
[campaign]
name = "v"
duration = 1.0
dt = 1e-3

[[robots]]
source = "two_link"

[[controllers]]
name = "pd"
kind = "computed_torque"
gains = "two_link"

[faults]
joints = ["joint2"]
factors = [0.5]
onsets = [0.5]
"""


def _plan(tmp_path: Path, *, robot: str = "", faults: str = "", edit=(), extra: str = "") -> Path:
    """The plan with lines added to [[robots]] and [faults], ``edit`` replaced, ``extra`` after."""
    text = PLAN.replace('source = "two_link"\n', f'source = "two_link"\n{robot}\n')
    text += faults + "\n" + extra
    for old, new in edit:
        assert old in text
        text = text.replace(old, new)
    p = tmp_path / "plan.toml"
    p.write_text(text)
    return p


def _refused(path: Path, match: str) -> str:
    """``load_campaign(path)`` fails naming the file once, with a message matching ``match``."""
    with pytest.raises(CampaignError, match=match) as info:
        load_campaign(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: ") and msg.count(str(path)) == 1, msg
    return msg


# ------------------------------------------------------------ 1. sizes bounded, estimate
def test_random_count_huge_is_refused_before_drawing(tmp_path):
    p = _plan(tmp_path, faults="random = { count = 100000000 }")
    t0 = time.perf_counter()
    _refused(
        p, rf"faults.random.count = 100000000; expected a whole number in \[0, {MAX_SCENARIOS}\]"
    )
    assert time.perf_counter() - t0 < 5.0


def test_plan_past_the_scenario_limit_is_refused_with_count_and_limit(tmp_path):
    # MAX_SCENARIOS random draws plus one healthy run: one past the limit, refused uncounted
    p = _plan(
        tmp_path,
        faults=f"healthy = true\nrandom = {{ count = {MAX_SCENARIOS}, onset = [0.1, 0.5] }}",
    )
    t0 = time.perf_counter()
    _refused(
        p,
        rf"the plan has {MAX_SCENARIOS + 2} scenarios \(1 robots x 1 controllers x "
        rf"{MAX_SCENARIOS + 2} faults\); the limit is MAX_SCENARIOS = {MAX_SCENARIOS}",
    )
    assert time.perf_counter() - t0 < 5.0


def test_estimate_gives_scenarios_steps_time_and_memory(tmp_path):
    c = load_campaign(_plan(tmp_path, faults="healthy = true"))
    e = c.estimate()
    assert isinstance(e, CampaignEstimate)
    assert e.scenarios == len(c.scenarios()) == 2
    assert e.steps == 2 * 1000
    assert 0 < e.cpu_seconds < 10 and e.wall_seconds(2) == pytest.approx(e.cpu_seconds / 2)
    assert e.rows_bytes > 0 and e.run_bytes > 0 and e.series_bytes == 0
    assert c.estimate(keep_series=True).series_bytes > 0
    assert "2 scenarios" in e.describe() and "rough" in e.describe()


def test_cli_prints_the_estimate_before_a_large_plan_starts(tmp_path, capsys, monkeypatch):
    started = []

    def fake_run(campaign, out, **kw):
        started.append(capsys.readouterr().out)  # what was printed before the run starts
        raise CampaignError("stop here")

    monkeypatch.setattr(campaign_pkg, "run_campaign", fake_run)
    factors = ", ".join(str(round(0.005 * k, 3)) for k in range(1, 201))  # 2 x 200 faults
    p = _plan(
        tmp_path,
        edit=[
            ("factors = [0.5]", f"factors = [{factors}]"),
            ('joints = ["joint2"]', 'joints = ["joint1", "joint2"]'),
        ],
    )
    assert main(["campaign", str(p), "--out", str(tmp_path / "o")]) == 2
    assert started and "campaign v: 400 scenarios" in started[0]
    assert f"the limit is {MAX_SCENARIOS} scenarios" in started[0]
    small = _plan(tmp_path)
    started.clear()
    assert main(["campaign", str(small), "--out", str(tmp_path / "o")]) == 2
    assert started and "scenarios," not in started[0]


# ------------------------------------------------------------ 2. validated before the first run
@pytest.mark.parametrize("onset", ["nan", "-1.0", "50.0"])
def test_onset_nan_negative_or_past_the_duration_is_refused_before_any_run(tmp_path, onset):
    p = _plan(tmp_path, edit=[("onsets = [0.5]", f"onsets = [{onset}]")])
    _refused(p, rf"faults.onsets\[0\] = {onset}; expected a finite time in \[0, duration = 1.0\) s")
    c = load_campaign(_plan(tmp_path))  # the same check on a campaign built in Python
    with pytest.raises(CampaignError, match=r"faults.onsets\[0\] = nan"):
        dataclasses.replace(c, faults=dataclasses.replace(c.faults, onsets=(math.nan,)))


def test_random_factor_outside_the_fault_kind_range_is_refused_before_any_run(tmp_path):
    p = _plan(tmp_path, faults="random = { count = 1, factor = [1.5, 3.0], onset = [0.2, 0.6] }")
    _refused(
        p,
        r"faults.random.factor = \[1.5, 3.0\]; expected \[low, high\] within the range of a "
        r"loss_of_effectiveness fault: the remaining effectiveness e in \(0, 1\]",
    )
    # a bias takes any finite value: the same range is valid for it
    ok = _plan(
        tmp_path,
        faults='kind = "bias"\nrandom = { count = 1, factor = [1.5, 3.0], onset = [0.2, 0.6] }',
    )
    assert len(load_campaign(ok).scenarios()) == 2


def test_random_onset_outside_the_run_is_refused_before_any_run(tmp_path):
    p = _plan(tmp_path, faults="random = { count = 1, onset = [0.2, 3.0] }")
    _refused(p, r"faults.random.onset = \[0.2, 3.0\]; expected \[low, high\] within \[0, dur")


def test_plant_seed_negative_is_refused_before_any_run(tmp_path):
    p = _plan(tmp_path, robot='plant = { preset = "from_urdf", seed = -1 }')
    _refused(p, r"robots\[0\].plant.seed = -1; expected a whole number >= 0")


@pytest.mark.parametrize(
    "amplitude, match",
    [
        ('"big"', r"'big'; expected a number >= 0 \[N m\]"),
        ("nan", r"nan; expected a finite number >= 0 \[N m\]"),
        ("-1", r"-1; expected a number >= 0 \[N m\]"),
    ],
    ids=["big", "nan", "negative"],
)
def test_disturbance_amplitude_not_a_finite_number_ge_0_is_refused_before_any_run(
    tmp_path, amplitude, match
):
    p = _plan(tmp_path, extra=f"[disturbance]\namplitude = {amplitude}\n")
    _refused(p, rf"disturbance.amplitude = {match}")


@pytest.mark.parametrize("dt", ["0.3", "1.0", "0.25"])
def test_dt_coarse_against_the_duration_is_refused_before_any_run(tmp_path, dt):
    p = _plan(tmp_path, edit=[("dt = 1e-3", f"dt = {dt}")])
    _refused(
        p,
        rf"campaign.dt = {dt} with campaign.duration = 1.0 \(.* periods\); expected a period "
        r"that divides the duration into a whole number of at least 10 periods",
    )


# ------------------------------------------------------------ 3. silently wrong values
def test_healthy_string_is_refused(tmp_path):
    p = _plan(tmp_path, faults='healthy = "false"')
    _refused(p, r"faults.healthy = 'false'; expected true or false \(a TOML boolean")


def test_start_on_reference_string_is_refused(tmp_path):
    p = _plan(tmp_path, robot='start_on_reference = "no"')
    _refused(p, r"robots\[0\].start_on_reference = 'no'; expected true or false")


@pytest.mark.parametrize(
    "reference, match",
    [
        ('{ kind = "paper", segment = 2.0 }', r"'segment' for a paper reference; it takes no key"),
        (
            '{ kind = "sinusoid", amplitude = 0.5, frequency = 0.5, offst = 0.1 }',
            r"'offst' for a sinusoid reference; it takes one of amplitude, frequency, offset, ph",
        ),
        ('{ kind = "panda_path", amplitude = 1.0 }', r"'amplitude' for a panda_path reference"),
    ],
    ids=["paper", "sinusoid", "panda_path"],
)
def test_unknown_reference_keys_are_refused_per_kind(tmp_path, reference, match):
    p = _plan(tmp_path, robot=f"reference = {reference}")
    _refused(p, rf"unknown key robots\[0\].reference.{match}")


def test_unknown_payload_keys_are_refused(tmp_path):
    p = _plan(
        tmp_path,
        robot='plant = { payload = { link = "link2", mass = 0.4, masss = 1.0 } }',
    )
    _refused(p, r"unknown key robots\[0\].plant.payload.'masss'; expected one of com, link, mass")


def test_negative_random_count_is_refused(tmp_path):
    p = _plan(tmp_path, faults="random = { count = -5 }")
    _refused(p, r"faults.random.count = -5; expected a whole number in \[0, ")


def test_campaign_extra_argument_is_refused(tmp_path, capsys):
    p = _plan(tmp_path)
    with pytest.raises(SystemExit) as info:
        main(["campaign", str(p), "extra", "--out", str(tmp_path / "o")])
    assert info.value.code == 2
    assert "unexpected argument 'extra'" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------ 4. our errors, not tracebacks
@pytest.mark.parametrize(
    "kw, match",
    [
        (
            {"robot": 'reference = { kind = "sinusoid", foo = 1 }'},
            r"unknown key robots\[0\].reference.'foo' for a sinusoid reference",
        ),
        (
            {"robot": 'reference = { kind = "sinusoid", amplitude = "big" }'},
            r"robots\[0\].reference.amplitude = 'big'; expected a number \[rad\]",
        ),
        (
            {"robot": 'reference = { kind = "panda_path", segment = "x" }'},
            r"robots\[0\].reference.segment = 'x'; expected a number > 0 \[s\]",
        ),
        (
            {"robot": 'plant = "franka_like"'},
            r"robots\[0\].plant = 'franka_like'; expected a table",
        ),
        (
            {"robot": 'locked_joints = "joint1"'},
            r"robots\[0\].locked_joints = 'joint1'; expected a list of strings",
        ),
    ],
    ids=[
        "sinusoid_foo",
        "sinusoid_amplitude_big",
        "segment_x",
        "plant_string",
        "locked_joints_string",
    ],
)
def test_bad_reference_plant_and_robot_values_are_campaign_errors(tmp_path, kw, match):
    _refused(_plan(tmp_path, **kw), match)


def test_binary_campaign_file_is_a_campaign_error(tmp_path):
    p = tmp_path / "plan.toml"
    p.write_bytes(b"\x00\xff\xfe")
    _refused(p, r"not a text file \(byte 1 is not UTF-8\); expected a TOML campaign plan")


@pytest.mark.parametrize(
    "top, block, match",
    [
        (
            'robots = "x"',
            '[[robots]]\nsource = "two_link"\n',
            r"robots = 'x'; expected a list of tables",
        ),
        (
            "controllers = 3",
            '[[controllers]]\nname = "pd"\nkind = "computed_torque"\ngains = "two_link"\n',
            r"controllers = 3; expected a list of tables \(\[\[controllers\]\] in TOML\)",
        ),
    ],
    ids=["robots_string", "controllers_number"],
)
def test_robots_or_controllers_not_arrays_of_tables_are_campaign_errors(
    tmp_path, top, block, match
):
    assert block in PLAN
    p = tmp_path / "plan.toml"
    p.write_text(top + "\n" + PLAN.replace(block, ""))
    _refused(p, match)


# ------------------------------------------------------------ 5. clear errors
def test_payload_without_link_names_the_key(tmp_path):
    p = _plan(tmp_path, robot="plant = { payload = { mass = 0.4 } }")
    _refused(p, r"robots\[0\].plant.payload.link is missing")


def test_payload_mass_string_names_the_key(tmp_path):
    p = _plan(tmp_path, robot='plant = { payload = { link = "link2", mass = "heavy" } }')
    _refused(p, r"robots\[0\].plant.payload.mass = 'heavy'; expected a number > 0 \[kg\]")


def test_plant_seed_string_names_the_key(tmp_path):
    p = _plan(tmp_path, robot='plant = { preset = "franka_like", seed = "x" }')
    _refused(p, r"robots\[0\].plant.seed = 'x'; expected a whole number >= 0")


def test_fault_joints_string_is_refused_naming_the_key(tmp_path):
    p = _plan(tmp_path, edit=[('joints = ["joint2"]', 'joints = "joint2"')])
    _refused(p, r"faults.joints = 'joint2'; expected a list of joint names or indices")


def test_campaign_errors_name_the_file_once(tmp_path, capsys):
    # a value of [campaign] (was "ds.toml: ds.toml: ..."), a cross-field check, a missing robot
    _refused(_plan(tmp_path, edit=[("duration = 1.0", 'duration = "x"')]), "campaign.duration")
    _refused(_plan(tmp_path, edit=[("onsets = [0.5]", "onsets = [2.0]")]), "faults.onsets")
    p = _plan(tmp_path, edit=[('source = "two_link"', 'source = "no_such_arm"')])
    assert main(["campaign", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith(f"ftc-pin: error: {p}: campaign 'v': robot 'no_such_arm'"), err
    assert err.count(str(p)) == 1, err


# ------------------------------------------------------------ 6. campaign report --help
def test_campaign_report_help_is_its_own(capsys):
    with pytest.raises(SystemExit) as info:
        main(["campaign", "report", "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: ftc-pin campaign report [-h] DIR")
    assert "--keep-series" not in out and "--scheduler" not in out
    with pytest.raises(SystemExit):
        main(["campaign", "--help"])
    out = capsys.readouterr().out
    assert "--keep-series" in out and "campaign report --help" in out


# ------------------------------------------------------------ the bundled plans stay valid
@pytest.mark.parametrize("name", ["campaign_two_link.toml", "campaign_panda.toml"])
def test_bundled_campaign_plans_pass_the_validation(name):
    c = load_campaign(ROOT / "examples" / name)
    c.check()
    assert c.estimate().scenarios == len(c.scenarios())
