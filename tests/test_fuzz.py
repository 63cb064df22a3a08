"""Fuzzing: every input ends in a result or an error of ours, never another exception or a hang.

Property-based tests (hypothesis) over the three doors a user's data comes in by:
the campaign TOML loader (and the plan's validation), the URDF pre-check and
loader, and the public constructors. Each example runs under a hang guard; the
example counts are fixed and the runs derandomised, so the suite stays within
its time and gives the same verdict on every machine.
"""

from __future__ import annotations

import contextlib
import copy
import inspect
import math
import os
import re
import signal
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ftc_pin
from ftc_pin import FtcPinError
from ftc_pin.studies.campaign import campaign_from_dict, load_campaign

#: ``FTC_PIN_FUZZ=N``: N random examples per test in place of the fixed, derandomised set
_DEEP = int(os.environ.get("FTC_PIN_FUZZ", "0"))
FUZZ = settings(
    max_examples=_DEEP or 120,
    deadline=None,
    derandomize=not _DEEP,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


class Hang(Exception):
    """An example ran past the guard."""


@contextlib.contextmanager
def hang_guard(seconds: float = 20.0):
    """Raise :class:`Hang` in the main thread if the block runs longer than ``seconds``."""

    def alarm(signum, frame):
        raise Hang(f"ran past {seconds} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def ours(fn, *args, **kwargs):
    """Call ``fn``; an error of ours is an answer, anything else fails the test."""
    with hang_guard():
        try:
            return fn(*args, **kwargs)
        except FtcPinError as exc:
            assert str(exc), f"{type(exc).__name__} without a message"
            return exc


# --------------------------------------------------------------------- values
finite = st.floats(-1e6, 1e6, allow_nan=False)
weird_floats = st.sampled_from([math.nan, math.inf, -math.inf, -1.0, 0.0, 1e300, -1e-300])
scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**12), 10**12),
    finite,
    weird_floats,
    st.text(max_size=6),
)
values = st.one_of(
    scalars,
    st.lists(st.one_of(finite, weird_floats, st.text(max_size=3)), max_size=8),
    st.dictionaries(st.text(max_size=5), scalars, max_size=3),
)
toml_scalars = st.one_of(
    st.booleans(),
    st.integers(-(10**9), 10**9),
    finite,
    weird_floats,
    st.text(max_size=6),
)
toml_values = st.one_of(
    toml_scalars,
    st.lists(toml_scalars, max_size=5),
    st.dictionaries(st.text(max_size=5), toml_scalars, max_size=3),
)

# --------------------------------------------------------------- the TOML door
VALID = {
    "campaign": {"name": "fuzz", "duration": 0.2, "dt": 1e-3, "seed": 0},
    "robots": [
        {
            "source": "two_link",
            "gravity": 9.8,
            "reference": {"kind": "paper"},
            "start_on_reference": True,
        }
    ],
    "controllers": [{"name": "pd", "kind": "computed_torque", "gains": "two_link"}],
    "faults": {
        "kind": "loss_of_effectiveness",
        "joints": ["joint2"],
        "factors": [0.5],
        "onsets": [0.1],
        "random": {"count": 1, "factor": [0.2, 0.9], "onset": [0.05, 0.15]},
        "healthy": True,
    },
    "disturbance": {"kind": "sinusoidal_velocity", "amplitude": 0.2},
}


def _paths(d, prefix=()):
    """Every (path, value) of a nested dict/list structure."""
    if isinstance(d, dict):
        for k, v in d.items():
            yield prefix + (k,), v
            yield from _paths(v, prefix + (k,))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield prefix + (i,), v
            yield from _paths(v, prefix + (i,))


PATHS = [p for p, _ in _paths(VALID)]
BOOLEAN_PATHS = [p for p, v in _paths(VALID) if isinstance(v, bool)]


def _set(d, path, value):
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value


def _delete(d, path):
    for k in path[:-1]:
        d = d[k]
    del d[path[-1]]


def test_the_fuzzed_plan_starts_valid():
    c = campaign_from_dict(copy.deepcopy(VALID))
    c.check()
    assert len(c.scenarios()) == 3


@FUZZ
@given(
    edits=st.lists(
        st.tuples(st.sampled_from(PATHS), st.one_of(toml_values, st.just("<delete>"))),
        min_size=1,
        max_size=3,
    ),
    extra=st.one_of(st.none(), st.tuples(st.sampled_from(PATHS), st.text(min_size=1, max_size=6))),
)
def test_campaign_plans_end_in_a_campaign_or_our_error(edits, extra):
    data = copy.deepcopy(VALID)
    for path, value in edits:
        try:
            if value == "<delete>":
                _delete(data, path)
            else:
                _set(data, path, value)
        except (KeyError, IndexError, TypeError):
            pass  # an earlier edit removed or replaced the parent
    if extra is not None:
        with contextlib.suppress(KeyError, IndexError, TypeError, AttributeError):
            parent = data
            for k in extra[0][:-1]:
                parent = parent[k]
            if isinstance(parent, dict) and extra[1] not in parent:
                parent[extra[1]] = 1
    c = ours(campaign_from_dict, data)
    if not isinstance(c, FtcPinError):
        checked = ours(c.check)
        if not isinstance(checked, FtcPinError):
            ours(c.scenarios)


@FUZZ
@given(path=st.sampled_from(BOOLEAN_PATHS), value=st.one_of(st.text(max_size=5), st.integers()))
def test_a_boolean_key_refuses_anything_but_a_boolean(path, value):
    """No silent change of meaning: ``healthy = "false"`` must not add a healthy run."""
    data = copy.deepcopy(VALID)
    _set(data, path, value)
    assert isinstance(ours(campaign_from_dict, data), FtcPinError)


@FUZZ
@given(blob=st.binary(max_size=300))
def test_any_campaign_file_ends_in_a_campaign_or_our_error(blob, tmp_path_factory):
    p = tmp_path_factory.mktemp("plan") / "plan.toml"
    p.write_bytes(blob)
    ours(load_campaign, p)


@FUZZ
@given(text=st.text(max_size=200))
def test_any_campaign_text_ends_in_a_campaign_or_our_error(text, tmp_path_factory):
    p = tmp_path_factory.mktemp("plan") / "plan.toml"
    p.write_text(text, encoding="utf-8")
    ours(load_campaign, p)


# ---------------------------------------------------------------- the URDF door
URDF = (Path(ftc_pin.__file__).parent / "urdf" / "two_link.urdf").read_text()
NUMBERS = list(re.finditer(r'"(-?[0-9.eE+-]+)"', URDF))


@FUZZ
@given(
    edits=st.lists(
        st.tuples(
            st.integers(0, len(NUMBERS) - 1),
            st.sampled_from(["nan", "inf", "-1", "0", "1e308", "x", "", "1 2", "-0.0", "1e-30"]),
        ),
        min_size=1,
        max_size=4,
        unique_by=lambda e: e[0],
    )
)
def test_urdf_numbers_end_in_a_robot_or_our_error(edits, tmp_path_factory):
    text = URDF
    for i, new in sorted(edits, key=lambda e: -NUMBERS[e[0]].start()):
        m = NUMBERS[i]
        text = text[: m.start(1)] + new + text[m.end(1) :]
    p = tmp_path_factory.mktemp("urdf") / "arm.urdf"
    p.write_text(text)
    ours(_load_quietly, p)


@FUZZ
@given(cut=st.integers(0, len(URDF)), junk=st.text(max_size=20))
def test_truncated_or_spliced_urdfs_end_in_a_robot_or_our_error(cut, junk, tmp_path_factory):
    p = tmp_path_factory.mktemp("urdf") / "arm.urdf"
    p.write_text(URDF[:cut] + junk + URDF[cut + len(junk) :])
    ours(_load_quietly, p)


def _load_quietly(path):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ftc_pin.load_robot(path)


# ----------------------------------------------------------- the constructors
def _constructors():
    from ftc_pin.plant.actuators import Actuators
    from ftc_pin.plant.change import PlantChange
    from ftc_pin.plant.presets import franka_like
    from ftc_pin.plant.sensors import Sensors

    return [
        ftc_pin.DSMCGains,
        ftc_pin.DSMCOptions,
        ftc_pin.CTCGains,
        ftc_pin.SMCGains,
        ftc_pin.PIDGains,
        ftc_pin.STAGains,
        ftc_pin.SafetyLimits,
        ftc_pin.Step,
        ftc_pin.Ramp,
        ftc_pin.Intermittent,
        ftc_pin.LossOfEffectiveness,
        ftc_pin.BiasActuator,
        ftc_pin.StuckActuator,
        ftc_pin.LockedJoint,
        ftc_pin.Sinusoid,
        ftc_pin.MinimumJerk,
        ftc_pin.MinimumJerkPath,
        ftc_pin.SinusoidalVelocityDisturbance,
        ftc_pin.make_fault,
        Actuators,
        Sensors,
        PlantChange,
        franka_like,
    ]


CONSTRUCTORS = _constructors()


def _params(fn):
    sig = inspect.signature(fn)
    return [
        p
        for p in sig.parameters.values()
        if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and p.name != "self"
    ]


@pytest.mark.parametrize("fn", CONSTRUCTORS, ids=lambda f: f.__name__)
@FUZZ
@given(data=st.data())
def test_public_constructors_end_in_an_object_or_our_error(fn, data):
    params = _params(fn)
    kwargs = {}
    for p in params:
        required = p.default is inspect.Parameter.empty
        if required or data.draw(st.booleans(), label=f"give {p.name}"):
            kwargs[p.name] = data.draw(
                st.one_of(values, st.builds(np.asarray, st.lists(finite, max_size=8))),
                label=p.name,
            )
    ours(fn, **kwargs)


@pytest.mark.parametrize(
    "cls",
    [
        "AdaptiveDSMC",
        "ComputedTorquePD",
        "ComputedTorquePID",
        "SlidingModeControl",
        "SuperTwistingSMC",
        "FixedDSMC",
    ],
)
@FUZZ
@given(data=st.data())
def test_for_robot_ends_in_a_controller_or_our_error(cls, data, two_link):
    fn = getattr(ftc_pin, cls).for_robot
    params = [p for p in _params(fn) if p.name not in ("robot",)]
    kwargs = {}
    for p in params:
        if p.default is inspect.Parameter.empty or data.draw(st.booleans(), label=p.name):
            kwargs[p.name] = data.draw(values, label=p.name)
    if data.draw(st.booleans(), label="unknown keyword"):
        kwargs["bogus"] = 1
    ours(fn, two_link, **kwargs)
