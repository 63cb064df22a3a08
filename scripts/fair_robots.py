"""Is every robot a fair test? The Kinova's scenario, the xArm7's damped joints (issue 18, item 8).

- **Kinova Jaco 2**: the benchmark's healthy test runs (its test paths) with every
  family's untuned ``for_robot`` design, on the ideal and the faithful plant, and
  on the ideal plant once more without the hedge of the families' rate bound
  (:mod:`ftc_pin.control.hedge`), with the share of periods its own bound changed
  the command; and the sliding-mode layer at the Kinova's folded home pose, against
  the inertia that ``for_robot``'s workspace samples find.
  Two things made the scenario unpassable before any fault: paths faster than
  the Jaco's 0.63 / 0.84 rad/s speed limits (the faithful plant aborts on the
  speed reflex) and the paper's 0.2 sin(q') N m, which asks the light wrist for
  hundreds of rad/s^2. The benchmark now caps every path at half the speed
  limits and scales the disturbance to the Panda's worst-case acceleration
  (:func:`~ftc_pin.studies.benchmark.cases.disturbance_of`). The ideal plant is
  also run with the old 0.2 N m, for comparison.
- **xArm7**: 0.2 rad, 0.5 Hz sinusoids about 0.3 rad at 1 kHz with 10 plant
  substeps, as a new user would try it, with and without the sampled-data
  inertia (:mod:`ftc_pin.control.sampled`) of the library's laws.

    python scripts/fair_robots.py      # about 2 min

It prints its figures; nothing is written.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ftc_pin import AdaptiveDSMC, ComputedTorquePD, SlidingModeControl, load_robot, simulate
from ftc_pin.control.workspace import workspace_stats
from ftc_pin.references import Sinusoid
from ftc_pin.robot.loading import example_robot_data_dir
from ftc_pin.studies.benchmark import cases as bench
from ftc_pin.studies.benchmark import evaluate as ev
from ftc_pin.studies.benchmark.families import DEFAULT_FAMILIES, family
from ftc_pin.studies.campaign.run import run_scenario

DT = bench.DT


def _row(name: str, case: bench.Case, amplitude: float | None = None, hedged: bool = True) -> str:
    """The untuned ``name`` on ``case``, as the benchmark runs it (a campaign scenario),
    with the disturbance's amplitude replaced by ``amplitude`` [N m] if given, and
    without the hedge of its rate bound if not ``hedged``."""
    controller = family(name).spec()
    if not hedged:
        controller = dataclasses.replace(controller, hedge=None)
    spec = case.spec(controller, ev.JUDGING, ev.HEALTHY_FROM)
    if amplitude is not None:
        spec = dataclasses.replace(
            spec, disturbance={"kind": "sinusoidal_velocity", "amplitude": amplitude}
        )
    row = run_scenario(spec)
    what = "recovered" if row["recovered"] else "not in the bands"
    if row["status"] != "ok":
        what = f"{row['status']}: {row['error'][:60]}"
    bound = f", own rate bound in {row['self_limited']:.0%} of periods" if not hedged else ""
    return f"worst {row['worst_motion']:.4f} rad, {what}{bound}"


def kinova_layer() -> None:
    """The sliding-mode layer on the Kinova's folded home pose: the largest (H^-1)_ii that
    ``for_robot``'s workspace samples find, against the home pose's, and the loop gain
    dt (H^-1)_ii k_i / phi_i inside the layer at home (the design aims at 0.5; with one
    period of delay the sampled loop needs < 1)."""
    r = bench.model_of("kinova")
    minv_home = np.diag(np.linalg.inv(r.mass_matrix(bench.home_of("kinova"))))
    print("Kinova, the SMC layer at the folded home pose:")
    print("  (H^-1)_ii at home [1/(kg m^2)]:", np.round(minv_home, 1))
    for n in (64, 1024, 8192):
        print(
            f"  largest (H^-1)_ii over {n:>4} samples:",
            np.round(workspace_stats(r, samples=n).minv_max, 1),
        )
    panda = bench.model_of("panda")
    for n in (64, 1024):
        print(
            f"  Panda, largest (H^-1)_ii over {n:>4} samples:",
            np.round(workspace_stats(panda, samples=n).minv_max, 1),
        )
    smc = SlidingModeControl.for_robot(r, DT)
    loop = DT * minv_home * np.asarray(smc.gains.k, float) / np.asarray(smc.gains.phi, float)
    print(
        f"  for_robot SMC ({workspace_stats(r).samples} samples): dt (H^-1)_ii k_i / phi_i at home",
        np.round(loop, 2),
    )


def kinova() -> None:
    print(f"Kinova: disturbance amplitude {bench.disturbance_of('kinova'):.4g} N m (was 0.2)")
    r = bench.model_of("kinova")
    grid = np.arange(0.0, bench.DURATION, DT)
    for key in ("panda", "kinova"):
        H = bench.model_of(key).mass_matrix(bench.home_of(key))
        norm = np.abs(np.linalg.inv(H)).sum(axis=1).max()
        print(
            f"  {key} at home: diag H [kg m^2]", np.round(np.diag(H), 5), f"||H^-1||_inf {norm:.4g}"
        )
    for key in ("panda", "ur5", "two_link"):  # unchanged by the cap
        rk = bench.model_of(key)
        share = max(
            float(np.max(np.abs(bench.reference_of(key, p).sample(grid)[1]) / rk.velocity_limit))
            for p in (*bench.TEST_PATHS, bench.TRAIN_PATH)
        )
        print(f"  {key}: largest peak speed / limit over the paths {share:.2f}")
    for path in bench.TEST_PATHS:
        ref = bench.reference_of("kinova", path)
        v = ref.sample(np.arange(0.0, bench.DURATION, DT))[1]
        share = np.abs(v).max(axis=0) / r.velocity_limit
        print(f"  path {path}: peak speed / limit per joint", np.round(share, 2))
    healthy = {
        plant: [c for c in bench.cases("kinova", plant, "test") if c.joint is None][::3]
        for plant in ("ideal", "faithful")
    }
    paths = ", ".join(str(c.path) for c in healthy["ideal"])
    for plant, runs in healthy.items():
        print(f"Kinova, healthy, {plant} plant, untuned for_robot designs (paths {paths}):")
        for name in DEFAULT_FAMILIES:
            for case in runs:
                print(f"  {name:>26}, path {case.path}: {_row(name, case)}")
    print(f"Kinova, healthy, ideal plant, the same designs without the hedge (paths {paths}):")
    for name in DEFAULT_FAMILIES:
        for case in healthy["ideal"]:
            print(f"  {name:>26}, path {case.path}: {_row(name, case, hedged=False)}")
    first = healthy["ideal"][0]
    print(f"Kinova, ideal plant, path {first.path}, with the paper's 0.2 N m instead:")
    for name in DEFAULT_FAMILIES:
        print(f"  {name:>26}: {_row(name, first, 0.2)}")


def xarm7() -> None:
    path = example_robot_data_dir() / "example-robot-data/robots/xarm_description/urdf/xarm7.urdf"
    r = load_robot(str(path))
    ref = Sinusoid(amplitude=0.2, frequency=0.5, offset=0.3, n=r.nv)
    q0, v0, _ = ref.evaluate(0.0)
    print(
        "xArm7, 0.2 rad at 0.5 Hz about 0.3 rad, 1 kHz, 10 substeps, 4 s: max |z| over the last 1 s"
    )
    for corrected in (False, True):
        laws = {
            "for_robot CTC-PD": ComputedTorquePD.for_robot(r, DT),
            "for_robot DSMC per joint": AdaptiveDSMC.for_robot(r, DT, law="per_joint"),
        }
        for name, ctrl in laws.items():
            if not corrected:
                ctrl._held = ctrl._held[:0]  # the continuous-time inertia, as before
            res = simulate(
                r, ctrl, ref, duration=4.0, dt=DT, q0=q0, v0=v0, substeps=10, progress=False
            )
            label = f"{name}, {'sampled-data' if corrected else 'continuous'} inertia"
            print(f"  {label:>52}:", np.round(np.abs(res.z[-1000:]).max(axis=0), 4))


if __name__ == "__main__":
    kinova_layer()
    kinova()
    xarm7()
