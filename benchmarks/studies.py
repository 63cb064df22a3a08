"""Do the studies keep both cores busy? The same work on one worker and on two.

    python benchmarks/studies.py            # about 15 minutes on 2 cores
    python benchmarks/studies.py --scale 0.3

For ``tune``, the held-out ``benchmark`` evaluation and a ``campaign``, a fixed
piece of work runs with ``workers=1`` (in this process) and ``workers=2`` (a
pool), from a fresh process each time so that neither inherits the other's warm
caches. The figure is simulated seconds per wall second, and the target is the
two-worker figure at least 1.9x the one-worker figure. Each pair must also give
the same numbers: the same trials, the same rows.

The work grows with ``--scale`` (trials, robots, fault onsets): at ``--scale 2``
one worker needs two (benchmark, campaign) to about five (tune) minutes per study.
The fixed cost of a pool (the workers start, import ftc_pin and load their
compiled kernels: a few seconds) is then a few percent; it is what a short study
loses.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

TARGET = 1.9

#: one study's work, run as ``python -c`` in a fresh process: prints a JSON line
SCRIPTS = {
    "tune": """
        from ftc_pin.studies.benchmark.tune import tune
        from ftc_pin.studies.benchmark.cases import DURATION
        fams = ["CTC-PD", "SMC", "DSMC per joint", "DSMC per joint + observer"]
        fams = fams[: max(1, round(len(fams) * SCALE / 4))]  # 5 training runs a trial
        doc = tune(["panda"], ["faithful"], OUT, controllers=fams, trials=TRIALS,
                   workers=WORKERS, progress=False)
        runs = sum(p["trials"] * p["train_runs"] for p in doc["presets"])
        result = {"simulated_s": runs * DURATION,
                  "numbers": [(p["controller"], p["params"], p["cost"]) for p in doc["presets"]]}
    """,
    "benchmark": """
        from ftc_pin.studies.benchmark.cases import DURATION, cases
        from ftc_pin.studies.benchmark.evaluate import run_case
        from ftc_pin.studies.runner import run_all
        fams = ["CTC-PD", "SMC", "DSMC per joint", "DSMC per joint + observer"]
        # held-out runs as the benchmark makes them: every family on the first test
        # cases of the faithful and the ideal plant (the whole test set is 135 per plant)
        n = max(1, round(6 * SCALE))
        tasks = [(f, {}, c) for p in ("faithful", "ideal") for c in cases("panda", p, "test")[:n]
                 for f in fams]
        rows = [r for _, r in run_all(run_case, tasks, workers=WORKERS, progress=False,
                                      cost=lambda t: t[2].cost())]
        result = {"simulated_s": len(rows) * DURATION,
                  "numbers": sorted((r["controller"], r["case"], r["cost"]) for r in rows)}
    """,
    "campaign": """
        from ftc_pin.studies.campaign import campaign_from_dict, run_campaign
        panda = {"source": "panda", "reference": {"kind": "panda_path", "segment": 1.5},
                 "start_on_reference": True}
        real = {**panda, "plant": {"preset": "franka_like",
                                   "payload": {"link": "panda_link7", "mass": 1.5}}}
        c = campaign_from_dict({
            "campaign": {"name": "scaling", "duration": 6.0, "dt": 1e-3},
            "robots": [panda, real],
            "controllers": [
                {"name": "DSMC", "kind": "adaptive_dsmc", "gains": "panda_1khz",
                 "options": {"law": "per_joint", "boundary_layer": "auto",
                             "clip_to_effort": True}},
                {"name": "CTC-PD", "kind": "computed_torque", "gains": "panda",
                 "options": {"clip_to_effort": True}},
            ],
            "faults": {"kind": "loss_of_effectiveness",
                       "joints": [f"panda_joint{j}" for j in range(1, 8)],
                       "factors": [0.3, 0.6, 0.9][: max(1, round(3 * SCALE))],
                       "onsets": [1.0, 1.5, 2.0, 2.5, 3.0, 3.5][: max(1, round(2 * SCALE))]},
        })
        res = run_campaign(c, OUT, workers=WORKERS, progress=False)
        df = res.table.sort_values("scenario")
        cols = [k for k in ("scenario", "status", "recovered", "max_error_after") if k in df]
        result = {"simulated_s": float(df["duration"].sum()),
                  "numbers": df[cols].astype(str).values.tolist()}
    """,
}


def run_study(name: str, workers: int, scale: float) -> dict:
    """One study in a fresh process: wall time, simulated seconds, and its numbers."""
    with tempfile.TemporaryDirectory() as tmp:
        body = textwrap.dedent(SCRIPTS[name])
        code = (
            "import json, time\n"
            f"OUT, WORKERS, SCALE = {tmp!r}, {workers}, {scale}\n"
            f"TRIALS = max(2, round(12 * {scale}))\n"
            "t0 = time.perf_counter()\n"
            f"{body}\n"
            "result['wall_s'] = time.perf_counter() - t0\n"
            "print(json.dumps(result, default=str))\n"
        )
        done = subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            cwd=Path(__file__).resolve().parents[1],
            check=False,
        )
    if done.returncode:
        raise RuntimeError(f"{name} with {workers} worker(s) failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


WARM = """
from ftc_pin.studies.benchmark.cases import cases
from ftc_pin.studies.benchmark.evaluate import run_case
for fam in ("CTC-PD", "SMC", "DSMC per joint", "DSMC per joint + observer"):
    run_case((fam, {}, cases("panda", "faithful", "test")[0]))
"""


CEILING = """
import sys, time
from ftc_pin import AdaptiveDSMC, load_robot, simulate
from ftc_pin.references import MinimumJerkPath
from ftc_pin.studies.panda import PANDA_WAYPOINTS
panda = load_robot("panda")
ref = MinimumJerkPath(PANDA_WAYPOINTS, 1.0)
q0, v0, _ = ref.evaluate(0.0)
def one(seconds):
    ctrl = AdaptiveDSMC.for_robot(panda, 1e-3, law="per_joint")
    simulate(panda, ctrl, ref, duration=seconds, dt=1e-3, q0=q0, v0=v0, progress=False)
one(0.1)
t0, n = time.perf_counter(), 0
while time.perf_counter() - t0 < float(sys.argv[1]):
    one(3.0)
    n += 1
print(n * 3.0 / (time.perf_counter() - t0))
"""


def machine_ceiling(seconds: float = 20.0) -> dict:
    """What two processes can do here: one simulation loop alone, then two at once.

    Two independent, identical processes on two cores share caches, memory bandwidth
    and (on a virtual machine) the host's cores; their total throughput over one
    alone is the most any pool of two workers can reach on this machine.
    """

    def start() -> subprocess.Popen:
        cmd = [sys.executable, "-c", CEILING, str(seconds)]
        return subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)

    alone = float(start().communicate()[0])
    pair = [start(), start()]
    both = sum(float(p.communicate()[0]) for p in pair)
    return {"one_process": alone, "two_processes": both, "ratio": both / alone}


def bench_studies(scale: float = 1.0, names=tuple(SCRIPTS)) -> dict:
    """Per study: simulated s per wall s on 1 and 2 workers, their ratio, identical numbers.

    A first process runs each family once, so that numba's on-disk cache holds every
    kernel: neither measured run pays for a compilation.
    """
    subprocess.run([sys.executable, "-c", WARM], check=True, capture_output=True)
    out: dict = {"machine_ceiling": machine_ceiling()}
    for name in names:
        one = run_study(name, 1, scale)
        two = run_study(name, 2, scale)
        r1 = one["simulated_s"] / one["wall_s"]
        r2 = two["simulated_s"] / two["wall_s"]
        out[name] = {
            "simulated_s": one["simulated_s"],
            "wall_s_1_worker": one["wall_s"],
            "wall_s_2_workers": two["wall_s"],
            "sim_per_wall_1_worker": r1,
            "sim_per_wall_2_workers": r2,
            "ratio": r2 / r1,
            "of_ceiling": r2 / r1 / out["machine_ceiling"]["ratio"],
            "target": TARGET,
            "met": r2 / r1 >= TARGET,
            "same_numbers": one["numbers"] == two["numbers"],
        }
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", type=float, default=2.0, help="the work's size (2: ~2 min each)")
    ap.add_argument("--studies", default=",".join(SCRIPTS), help="comma-separated")
    args = ap.parse_args()
    res = bench_studies(args.scale, tuple(args.studies.split(",")))
    cap = res.pop("machine_ceiling")
    print(f"two processes at once: {cap['ratio']:.2f}x one alone (the machine's ceiling)")
    for name, r in res.items():
        print(
            f"{name:10s} {r['simulated_s']:7.0f} simulated s: 1 worker {r['wall_s_1_worker']:6.1f}"
            f" s, 2 workers {r['wall_s_2_workers']:6.1f} s, ratio {r['ratio']:.2f}"
            f" ({r['of_ceiling']:.0%} of the ceiling; target >= {TARGET}: "
            f"{'met' if r['met'] else 'not met'}), "
            f"same numbers: {'yes' if r['same_numbers'] else 'NO'}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
