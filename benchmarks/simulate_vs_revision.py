"""simulate() against an earlier revision of ftc_pin: the same runs, timed in the same session.

    python benchmarks/simulate_vs_revision.py                 # against 477ae07 (before the loop)
    python benchmarks/simulate_vs_revision.py --rev HEAD~3 --rounds 5

The earlier revision is checked out in a temporary git worktree; the two
versions run alternately in fresh processes (each warms its kernels up first),
``--rounds`` times, and each scenario keeps its fastest time per version. The
ratios (this tree / the revision) are what the machine's noise cannot move
much; the results' bytes are compared too (bit for bit). Prints a table and
writes ``benchmarks/simulate_vs_revision.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: the runs, written for both the old and the new layout of the package
SCENARIOS = r"""
import hashlib, json, sys, time, warnings
import numpy as np
from ftc_pin import (AdaptiveDSMC, ComputedTorquePD, DSMCGains, LossOfEffectiveness, Sinusoid,
                     SinusoidalVelocityDisturbance, Step, load_robot, simulate)
try:
    from ftc_pin.active import ObserverCompensated
except ImportError:
    from ftc_pin.control.active import ObserverCompensated
from ftc_pin.plant import franka_like, payload_at
from ftc_pin.references import MinimumJerkPath
from ftc_pin.studies.panda import PANDA_WAYPOINTS

warnings.simplefilter("ignore")
two = load_robot("two_link", gravity=9.8)
panda = load_robot("panda")
plant = payload_at(panda, "panda_link7", 1.5, com=(0, 0, 0.05))
preset = franka_like(seed=0)
ref = MinimumJerkPath(PANDA_WAYPOINTS, 1.5)
q0, v0, _ = ref.evaluate(0.0)
runs = {
    "paper case, two-link, 1e-4 s, 2 s": lambda: simulate(
        two, AdaptiveDSMC(two, DSMCGains.two_link_tuned(), dt=1e-4), Sinusoid.paper(),
        duration=2.0, dt=1e-4,
        faults=[LossOfEffectiveness("joint2", schedule=Step(1.0), factor=0.2)],
        disturbance=SinusoidalVelocityDisturbance(0.2), progress=False),
    "Panda, DSMC per joint, ideal, 3 s": lambda: simulate(
        panda, AdaptiveDSMC.for_robot(panda, dt=1e-3, law="per_joint"), ref, duration=3.0,
        dt=1e-3, q0=q0, v0=v0, progress=False),
    "Panda, CTC-PD + observer, realistic, 3 s": lambda: simulate(
        panda, ObserverCompensated(ComputedTorquePD.for_robot(panda, 1e-3, latency=preset.latency),
                                   30.0, drive=preset.actuators),
        ref, duration=3.0, dt=1e-3, q0=q0, v0=v0, plant=plant, actuators=preset.actuators,
        sensors=preset.sensors,
        faults=[LossOfEffectiveness("panda_joint2", schedule=Step(1.0), factor=0.7)],
        progress=False),
}
out = {}
for name, fn in runs.items():
    fn()
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter(); r = fn(); best = min(best, time.perf_counter() - t0)
    h = hashlib.sha256()
    for f in ("q", "v", "q_meas", "v_meas", "tau_cmd", "tau_applied", "fault_active"):
        h.update(np.ascontiguousarray(getattr(r, f)).tobytes())
    out[name] = {"s": best, "us_per_step": best / (len(r.t) - 1) * 1e6, "sha": h.hexdigest()}
print(json.dumps(out))
"""


#: an editable install (scikit-build-core's) maps ``ftc_pin`` to this tree by a finder at
#: the front of ``sys.meta_path``, ahead of PYTHONPATH: the revision's run removes it
NO_EDITABLE = """
import sys
sys.meta_path[:] = [f for f in sys.meta_path if not type(f).__module__.startswith("_editable")]
"""

WHICH = """
import ftc_pin
try:
    from ftc_pin.plant import native
    _step = native.STATUS
except ImportError:
    _step = "none (no compiled step in this tree)"
print(json.dumps({"ftc_pin": ftc_pin.__file__, "compiled_step": _step}))
"""


def run_version(src: Path, editable: bool) -> tuple[dict, dict]:
    """The scenarios' times and digests with ``src`` first on the path, and what ran."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    code = ("" if editable else NO_EDITABLE) + SCENARIOS + WHICH
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=src.parent
    )
    if done.returncode != 0:
        raise SystemExit(f"the run with {src} failed:\n{done.stderr[-2000:]}")
    lines = done.stdout.strip().splitlines()
    which = json.loads(lines[-1])
    if not Path(which["ftc_pin"]).resolve().is_relative_to(src.resolve()):
        raise SystemExit(f"the run meant for {src} imported {which['ftc_pin']}")
    return json.loads(lines[-2]), which


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", default="477ae07", help="the revision to compare with")
    ap.add_argument("--rounds", type=int, default=3, help="alternations (default: 3)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="ftc_pin-rev-") as tmp:
        wt = Path(tmp) / "tree"
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(wt), args.rev],
            check=True,
            capture_output=True,
        )
        try:
            best: dict[str, dict[str, dict]] = {"revision": {}, "this tree": {}}
            ran: dict[str, dict] = {}
            for _ in range(args.rounds):
                for label, src, editable in (
                    ("revision", wt / "src", False),
                    ("this tree", ROOT / "src", True),
                ):
                    runs, ran[label] = run_version(src, editable)
                    for name, r in runs.items():
                        old = best[label].get(name)
                        if old is None or r["s"] < old["s"]:
                            best[label][name] = r
        finally:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(wt)],
                check=False,
                capture_output=True,
            )
    rows = {}
    print(f"simulate(): this tree against {args.rev}, fastest of {args.rounds} x 3 runs each")
    for label, which in ran.items():
        print(f"  {label}: {which['ftc_pin']}; compiled plant step {which['compiled_step']}")
    print("| run | revision [us/step] | this tree [us/step] | ratio | same bytes |")
    print("|---|---|---|---|---|")
    for name, old in best["revision"].items():
        new = best["this tree"][name]
        ratio = new["s"] / old["s"]
        same = new["sha"] == old["sha"]
        rows[name] = {
            "revision_us": old["us_per_step"],
            "this_us": new["us_per_step"],
            "ratio": ratio,
            "bit_for_bit": same,
        }
        print(
            f"| {name} | {old['us_per_step']:.1f} | {new['us_per_step']:.1f} | {ratio:.3f} | "
            f"{'yes' if same else 'NO'} |"
        )
    Path(__file__).with_name("simulate_vs_revision.json").write_text(
        json.dumps({"rev": args.rev, "rounds": args.rounds, "ran": ran, "runs": rows}, indent=1)
    )


if __name__ == "__main__":
    main()
