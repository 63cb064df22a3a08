"""The realistic-plant example runs headless and shows the observer's recovery."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "realistic_panda.py"


def test_realistic_panda_example_runs_and_the_observer_recovers(tmp_path):
    out = subprocess.run(
        [sys.executable, str(EXAMPLE), "--plot", str(tmp_path / "f.png")],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    ).stdout
    last = [float(x) for x in re.findall(r"last second ([0-9.]+) rad", out)]
    assert len(last) == 2, out
    # the observer's feed-forward brings the arm back under the unmodelled payload and fault
    assert last[1] < 0.01 < last[0], out
    assert (tmp_path / "f.png").stat().st_size > 10_000


def test_replay_overlay_shows_the_detection_and_the_estimate(two_link, tmp_path):
    import json

    import numpy as np

    from ftc_pin import ComputedTorquePD, LossOfEffectiveness, MinimumJerkPath, Step, simulate
    from ftc_pin.diagnosis import Detection, Diagnosis
    from ftc_pin.viewer import FaultViewer

    ref = MinimumJerkPath(np.array([[0.3, 0.5], [0.3, 0.5]]), 0.2)
    q0, v0, _ = ref.evaluate(0.0)
    res = simulate(
        two_link,
        ComputedTorquePD.for_robot(two_link, 1e-3),
        ref,
        duration=0.3,
        dt=1e-3,
        q0=q0,
        v0=v0,
        faults=[LossOfEffectiveness("joint2", schedule=Step(0.1), factor=0.5)],
    )
    ev = Detection(0.12, (1,), "loss_of_effectiveness", (0.49,), (0.02,), ("joint2",))
    n = len(res.t)
    z = np.zeros((n, 2))
    diag = Diagnosis(res.t, z, z, z, z, z, z, np.ones(2), (ev,), two_link.joint_names)
    with FaultViewer(two_link, live=False) as viewer:
        path = viewer.save_html(res, tmp_path / "r.html", diagnosis=diag)
    html = path.read_text()
    start = html.index("var s = ") + len("var s = ")
    sched = json.loads(html[start : html.index(";\n", start)])
    assert sched["detections"] == [{"time": 0.12, "text": "detected at 0.12 s: joint2 (e^ = 0.49)"}]
