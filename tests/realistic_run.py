"""One realistic Panda run in a fresh process, for the tests that compare two paths by bytes.

``python tests/realistic_run.py`` prints one JSON line: the kernels' backend (numba or
plain Python), whether the compiled plant step is loaded and its status, how many of
the plant engine's fused periods the compiled step took, and the SHA-256 of every
recorded signal. The tests run it under different environments (``NUMBA_DISABLE_JIT``,
``FTC_PIN_NATIVE``) and compare the digests: per-joint DSMC with the momentum observer,
the franka-like drive and sensors, a 1.5 kg payload, the paper's disturbance and a loss
of effectiveness on joint 2.
"""

from __future__ import annotations

import hashlib
import json


def main() -> None:
    from ftc_pin import (
        AdaptiveDSMC,
        LossOfEffectiveness,
        SinusoidalVelocityDisturbance,
        Step,
        _jit,
        load_robot,
        simulate,
    )
    from ftc_pin.active import ObserverCompensated
    from ftc_pin.plant import franka_like, native, payload_at
    from ftc_pin.plant.engine import PinocchioEngine
    from ftc_pin.references import MinimumJerkPath
    from ftc_pin.studies.panda import PANDA_WAYPOINTS

    used: list[bool] = []  # per fused period: did the compiled step take it?
    fused = PinocchioEngine._advance_fused

    def spy(self, *args):
        used.append(bool(self.native and self._native is not None))
        return fused(self, *args)

    PinocchioEngine._advance_fused = spy

    panda = load_robot("panda")
    pre = franka_like(seed=3)
    ref = MinimumJerkPath(PANDA_WAYPOINTS, 1.0)
    q0, v0, _ = ref.evaluate(0.0)
    ctrl = ObserverCompensated(
        AdaptiveDSMC.for_robot(panda, pre.dt, law="per_joint"), 30.0, drive=pre.actuators
    )
    res = simulate(
        panda, ctrl, ref, duration=0.15, dt=pre.dt, q0=q0, v0=v0,
        plant=payload_at(panda, "panda_link7", 1.5), actuators=pre.actuators,
        sensors=pre.sensors, disturbance=SinusoidalVelocityDisturbance(0.2),
        faults=[LossOfEffectiveness("panda_joint2", schedule=Step(0.05), factor=0.6)],
        progress=False,
    )  # fmt: skip
    h = hashlib.sha256()
    for name in ("q", "v", "q_meas", "v_meas", "tau_cmd", "tau_applied", "saturated"):
        h.update(getattr(res, name).tobytes())
    out = {
        "backend": _jit.BACKEND,
        "native": native.AVAILABLE,
        "status": native.STATUS,
        "compiled_steps": sum(used),
        "steps": len(used),
        "digest": h.hexdigest(),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
