"""The compiled plant step (ftc_pin.plant.native) against the plain-Python fused path.

The two must give the same bytes: the same operations in the same order, and the same
ABA (the pin wheel's). The README's install builds the extension; these tests fail
when it was not built, unless FTC_PIN_NATIVE=0 says it is off on purpose.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ftc_pin import (
    SinusoidalVelocityDisturbance,
    load_robot,
)
from ftc_pin.disturbances import DisturbanceSum, SigmoidFriction
from ftc_pin.plant import PlantChange, make_plant, native
from ftc_pin.plant.engine import PinocchioEngine

OFF = os.environ.get("FTC_PIN_NATIVE") == "0"
needs_native = pytest.mark.skipif(not native.AVAILABLE, reason=native.STATUS)


def same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.skipif(OFF, reason="FTC_PIN_NATIVE=0: the compiled step is off on purpose")
def test_the_install_built_the_compiled_step():
    assert native.AVAILABLE, native.STATUS
    assert native.STATUS.startswith("on: built against pin " + pin.__version__)
    assert len(native.SOURCE_SHA256) == 64


def _pair(robot, disturbance, substeps, integrator):
    fast = PinocchioEngine(robot, disturbance, substeps=substeps, integrator=integrator)
    slow = PinocchioEngine(robot, disturbance, substeps=substeps, integrator=integrator)
    slow.native = False
    assert fast.native and fast._fused and slow._fused
    return fast, slow


@needs_native
@pytest.mark.parametrize("integrator", ["rk4", "semi_implicit_euler"])
@pytest.mark.parametrize("substeps", [1, 4])
@pytest.mark.parametrize(
    "disturbance",
    [
        None,
        SinusoidalVelocityDisturbance((0.3, 0.0, 0.1, 0.2, 0.05, 0.01, 0.002)),
        SigmoidFriction.panda(),
        DisturbanceSum((SigmoidFriction.panda(), SinusoidalVelocityDisturbance(0.2))),
    ],
)
def test_the_compiled_step_is_the_python_step_bit_for_bit(integrator, substeps, disturbance):
    panda = load_robot("panda")
    rng = np.random.default_rng(substeps)
    plant = make_plant(panda, PlantChange(damping=0.5, coulomb=0.2))  # friction on every joint
    for robot in (panda, plant):
        fast, slow = _pair(robot, disturbance, substeps, integrator)
        for _ in range(25):
            q = pin.randomConfiguration(robot.model)
            v, tau = rng.normal(0, 2, 7), rng.normal(0, 20, 7)
            v[rng.integers(7)] = 0.0  # sgn(0) and the sigmoid at rest
            a = fast.advance(0.1, q, v, tau, 1e-3, None)
            b = slow.advance(0.1, q, v, tau, 1e-3, None)
            assert same(a[0], b[0]) and same(a[1], b[1])
            assert a[0] is not q and a[1] is not v  # new arrays, as the engine promises


@needs_native
def test_the_two_link_paper_plant_is_the_same_and_the_inputs_are_not_changed():
    robot = load_robot("two_link", gravity=9.8)
    fast, slow = _pair(robot, SinusoidalVelocityDisturbance(0.2), 1, "rk4")
    q, v, tau = np.array([0.3, -0.2]), np.array([0.1, 0.4]), np.array([2.0, -1.0])
    keep = q.copy(), v.copy(), tau.copy()
    qa, va = fast.advance(0, q, v, tau, 1e-4, None)
    assert all(same(x, y) for x, y in zip((q, v, tau), keep))  # the inputs are not changed
    qb, vb = slow.advance(0, q, v, tau, 1e-4, None)
    for k in range(2000):  # 0.2 s of the paper's plant, each result the next state
        assert same(qa, qb) and same(va, vb), k
        u = tau * np.cos(k * 1e-3)
        qa, va = fast.advance(0, qa, va, u, 1e-4, None)
        qb, vb = slow.advance(0, qb, vb, u, 1e-4, None)


def same_but_nan_payload(a: np.ndarray, b: np.ndarray) -> bool:
    """The same bytes, except which NaN (with two NaN operands, which one an add returns
    is not specified)."""
    nan = np.isnan(a)
    return bool(np.array_equal(nan, np.isnan(b)) and a[~nan].tobytes() == b[~nan].tobytes())


@needs_native
@pytest.mark.parametrize("where", ["tau", "v"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, -0.0, 1e300])
def test_non_finite_and_extreme_inputs_give_what_python_gives(where, bad):
    """The sine's non-finite branch, sgn of -0.0 and NaN, the sigmoid's exp overflow."""
    panda = load_robot("panda")
    plant = make_plant(panda, PlantChange(damping=0.5, coulomb=0.2))
    dist = DisturbanceSum((SigmoidFriction.panda(), SinusoidalVelocityDisturbance(0.2)))
    for substeps in (1, 2):
        fast, slow = _pair(plant, dist, substeps, "rk4")
        q, v, tau = np.full(7, 0.1), np.full(7, 0.2), np.full(7, 1.0)
        (tau if where == "tau" else v)[3] = bad
        with np.errstate(all="ignore"):
            a = fast.advance(0.0, q, v, tau, 1e-3, None)
            b = slow.advance(0.0, q, v, tau, 1e-3, None)
        for x, y in zip(a, b):
            assert same_but_nan_payload(x, y)


@needs_native
def test_states_that_are_not_float64_take_the_python_path_and_do_not_crash():
    """eigenpy cannot write a float64 result into a float32 array: the engine passes
    only float64 states to the compiled step, and the Python path takes the rest."""
    panda = load_robot("panda")
    fast, slow = _pair(panda, SinusoidalVelocityDisturbance(0.2), 1, "rk4")
    base = np.linspace(-0.5, 0.5, 14)
    for q, v, tau in (
        (base[:7].astype(np.float32), base[7:].astype(np.float32), np.ones(7, np.float32)),
        (base[::2], base[1::2], np.ones(14)[::2]),  # float64 views with a stride
    ):
        a, b = fast.advance(0.0, q, v, tau, 1e-3, None), slow.advance(0.0, q, v, tau, 1e-3, None)
        assert same(a[0], b[0]) and same(a[1], b[1])


@needs_native
def test_substeps_or_integrator_changed_later_take_the_python_path():
    panda = load_robot("panda")
    rng = np.random.default_rng(5)
    fast, _ = _pair(panda, SinusoidalVelocityDisturbance(0.2), 1, "rk4")
    fast.substeps, fast.integrator = 3, "semi_implicit_euler"
    ref = PinocchioEngine(panda, SinusoidalVelocityDisturbance(0.2), 3, "semi_implicit_euler")
    ref.native = False
    q, v, tau = pin.randomConfiguration(panda.model), rng.normal(size=7), rng.normal(size=7)
    a, b = fast.advance(0.0, q, v, tau, 1e-3, None), ref.advance(0.0, q, v, tau, 1e-3, None)
    assert same(a[0], b[0]) and same(a[1], b[1])


@needs_native
def test_the_extension_imports_pinocchios_aba_instead_of_compiling_a_copy():
    """The ABA is the explicit instantiation in the wheel's libpinocchio_default (the one
    pinocchio.aba runs): an undefined symbol of the extension, not a local one."""
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("no nm on this machine")
    lib = native._ext.__file__
    undefined = subprocess.run(
        [nm, "-D", "-C", "--undefined-only", lib], capture_output=True, text=True, check=True
    ).stdout
    assert any("pinocchio::aba<" in line for line in undefined.splitlines())
    local = subprocess.run([nm, "-C", lib], capture_output=True, text=True, check=True).stdout
    assert not any(
        " t " in line.lower() and "AbaLocalConventionForwardStep1" in line
        for line in local.splitlines()
    )


@needs_native
def test_wrong_sizes_are_refused_with_a_message_not_a_crash():
    panda = load_robot("panda")
    m, d = panda.model, panda.model.createData()
    z = np.zeros(7)
    make = [7, 1, True, z, np.zeros(28), False, z, z, False]
    for i, name in ((3, "amp"), (4, "sig"), (6, "damping")):
        bad = list(make)
        bad[i] = np.zeros(3)
        with pytest.raises(ValueError, match=f"{name} has 3 elements, expected"):
            native.FusedStep(*bad)
    with pytest.raises(ValueError, match="substeps < 1"):
        native.FusedStep(7, 0, *make[2:])
    step = native.FusedStep(*make)
    call = [m, d, z, z, z, 1e-3, np.empty(7), np.empty(7)]
    for i, name in ((2, "q"), (4, "tau"), (6, "q_out")):
        bad = list(call)
        bad[i] = np.zeros(3)
        with pytest.raises(ValueError, match=f"{name} has 3 elements, expected"):
            step.advance(*bad)
    two = load_robot("two_link").model
    with pytest.raises(ValueError, match="the model's nq has 2 elements, expected 7"):
        step.advance(two, two.createData(), *call[2:])
    with pytest.raises(ValueError, match="the data is not the model's"):
        step.advance(m, two.createData(), *call[2:])
    for i, name in ((3, "v"), (7, "v_out")):
        bad = list(call)
        bad[i] = np.zeros(5)
        with pytest.raises(ValueError, match=f"{name} has 5 elements, expected 7"):
            step.advance(*bad)


#: one realistic run in a fresh process (its docstring says what it prints)
RUN = str(Path(__file__).with_name("realistic_run.py"))


@needs_native
def test_a_realistic_run_is_the_same_with_the_compiled_step_off():
    """FTC_PIN_NATIVE=0 switches to the Python path: the same run, the same bytes."""
    out = {}
    for flag in ("1", "0"):
        env = {**os.environ, "FTC_PIN_NATIVE": flag}
        done = subprocess.run(
            [sys.executable, RUN], env=env, capture_output=True, text=True, timeout=300
        )
        assert done.returncode == 0, done.stderr
        got = json.loads(done.stdout.strip().splitlines()[-1])
        out[got["native"]] = got
    assert set(out) == {True, False}
    assert out[False]["status"] == "off: FTC_PIN_NATIVE=0 in the environment"
    assert out[True]["digest"] == out[False]["digest"]
    assert out[True]["compiled_steps"] == out[True]["steps"] == 150  # every period
    assert out[False]["compiled_steps"] == 0 and out[False]["steps"] == 150


def test_the_code_digest_covers_the_compiled_source():
    from ftc_pin.studies.provenance import source_files

    src = [p for p in source_files() if p.name == "_native.cpp"]
    assert len(src) == 1
    if native.AVAILABLE:  # the extension was built from the source that is shipped
        assert hashlib.sha256(src[0].read_bytes()).hexdigest() == native.SOURCE_SHA256


@needs_native
def test_an_extension_built_from_another_source_is_not_used(tmp_path):
    """An editable install whose C++ file was edited after the build falls back."""
    src = Path(native.__file__).with_name("_native.cpp")
    other = tmp_path / "_native.cpp"
    other.write_bytes(src.read_bytes() + b"// edited\n")
    ext, status = native._load(other)
    assert ext is None and status.startswith("built from another _native.cpp")
    assert native._load(src)[0] is not None
