"""Why two robots are not a fair test yet (issue 18, item 8): a measurement, not a fix.

- **Kinova Jaco 2**: the benchmark's healthy scenario on the *ideal* plant, with
  and without its 0.2 sin(q') N m disturbance, under the ``for_robot`` CTC-PD
  (per-joint and uniform bandwidths). The Jaco's wrist inertias at the path's start
  are so small that 0.2 N m asks for hundreds of rad/s^2.
- **xArm7**: 0.2 rad, 0.5 Hz sinusoids about 0.3 rad at 1 kHz with 10 plant
  substeps, as a new user would try it. Joint 7 (1.4e-4 kg m^2, 2 N m s/rad)
  relaxes ~14 times within one control period, so under a held torque it is
  velocity-driven and H a is the wrong torque per unit acceleration. Beside the
  library's laws, a *prototype* CTC-PD defined here uses the sampled-data
  inertia H_ii x / (1 - e^-x), x = d_i (H^-1)_ii dt, on the diagonal: a
  candidate design, not part of ftc_pin.

    python scripts/fair_robots.py      # about 1 min

It prints its figures (max |z| per joint); nothing is written.
"""

from __future__ import annotations

import numpy as np

from ftc_pin import AdaptiveDSMC, ComputedTorquePD, load_robot, simulate
from ftc_pin.control.base import Controller
from ftc_pin.references import Sinusoid
from ftc_pin.robot.loading import example_robot_data_dir
from ftc_pin.studies.benchmark.cases import DT, Case, model_of, reference_of


class SampledInertiaCTC(Controller):
    """Prototype: computed-torque PD with the sampled-data inertia on the diagonal."""

    def __init__(self, robot, dt, kp, kd):
        super().__init__(robot, dt)
        self.kp, self.kd = np.asarray(kp), np.asarray(kd)

    def update(self, q, v, q_ref, v_ref, a_ref):
        H = self.robot.mass_matrix(q)
        x = self.robot.damping * np.diag(np.linalg.inv(H)) * self.dt
        f = np.where(x > 1e-9, x / -np.expm1(-np.maximum(x, 1e-12)), 1.0)
        H = H + np.diag(np.diag(H) * (f - 1.0))
        a = a_ref + self.kd * (v_ref - v) + self.kp * (q_ref - q)
        self._steps += 1
        return H @ a + self.robot.nonlinear_effects(q, v) + self.robot.friction(v)


def kinova() -> None:
    r = model_of("kinova")
    ref = reference_of("kinova", 7)
    q0, v0, _ = ref.evaluate(0.0)
    rig = Case("kinova", "ideal", None, 1.0, 0.0, 31, "test", 7, 0, 1300).rig()
    print("Kinova, healthy, path 7, ideal plant, 1 s, for_robot CTC-PD: max |z| [rad] per joint")
    print("  diag H at the path's start [kg m^2]:", np.round(np.diag(r.mass_matrix(q0)), 5))
    for bw in ("per_joint", "uniform"):
        for label, dist in (("no disturbance", None), ("0.2 sin(q') N m", rig.disturbance)):
            ctrl = ComputedTorquePD.for_robot(r, DT, bandwidth=bw)
            res = simulate(
                r, ctrl, ref, duration=1.0, dt=DT, q0=q0, v0=v0, disturbance=dist, progress=False
            )
            print(f"  {bw:>9}, {label:>15}:", np.round(np.abs(res.z).max(axis=0), 4))


def xarm7() -> None:
    path = example_robot_data_dir() / "example-robot-data/robots/xarm_description/urdf/xarm7.urdf"
    r = load_robot(str(path))
    ref = Sinusoid(amplitude=0.2, frequency=0.5, offset=0.3, n=r.nv)
    q0, v0, _ = ref.evaluate(0.0)
    pd = ComputedTorquePD.for_robot(r, DT)
    laws = {
        "for_robot CTC-PD": pd,
        "for_robot DSMC per joint": AdaptiveDSMC.for_robot(r, DT, law="per_joint"),
        "prototype sampled-inertia CTC-PD": SampledInertiaCTC(r, DT, pd.gains.kp, pd.gains.kd),
    }
    print(
        "xArm7, 0.2 rad at 0.5 Hz about 0.3 rad, 1 kHz, 10 substeps, 4 s: max |z| over the last 1 s"
    )
    for name, ctrl in laws.items():
        res = simulate(r, ctrl, ref, duration=4.0, dt=DT, q0=q0, v0=v0, substeps=10, progress=False)
        print(f"  {name:>32}:", np.round(np.abs(res.z[-1000:]).max(axis=0), 4))


if __name__ == "__main__":
    kinova()
    xarm7()
