"""Every example runs headless; the MeshCat replay is a self-contained HTML file."""

from __future__ import annotations

import base64
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import umsgpack

from ftc_pin import FaultError, FtcPinError, MinimumJerk, load_robot
from ftc_pin.references import MinimumJerkPath, check_reference_limits
from ftc_pin.studies.panda import PANDA_WAYPOINTS

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
URDF = Path(__file__).resolve().parents[1] / "urdf" / "two_link.urdf"


def run_example(name, *args, tmp_path, code=0):
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == code, proc.stdout + proc.stderr
    return proc.stdout


def test_paper_two_link_example(tmp_path):
    out = run_example("paper_two_link.py", "--case", "2", "--html", "case2.html", tmp_path=tmp_path)
    assert "fault-tolerance time" in out
    assert (tmp_path / "out/paper_two_link/case2_tracking.png").stat().st_size > 10_000
    assert (tmp_path / "case2.html").stat().st_size > 100_000


def test_panda_fault_example(tmp_path):
    out = run_example("panda_fault.py", tmp_path=tmp_path)
    assert "panda_joint7" in out and "xi_hat(end)" in out
    assert (tmp_path / "out/panda_fault/panda_errors.png").exists()
    # the paper's law at 1 kHz: the run stops with the time and joint, and the exit code says so
    out = run_example("panda_fault.py", "--law", "paper", tmp_path=tmp_path, code=1)
    assert "diverged at t = 3." in out


def test_own_urdf_example(tmp_path):
    out = run_example("own_urdf.py", str(URDF), "--fault-joint", "joint2", tmp_path=tmp_path)
    assert "e = 0.5 on 'joint2'" in out
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/></robot>")
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / "own_urdf.py"), str(bad)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2 and "has no movable joint" in proc.stdout


def test_replay_html_is_self_contained(two_link, tmp_path):
    from ftc_pin import (
        AdaptiveDSMC,
        DSMCGains,
        Intermittent,
        LossOfEffectiveness,
        Sinusoid,
        simulate,
    )
    from ftc_pin.viewer import FaultViewer

    dt = 1e-3
    ctrl = AdaptiveDSMC(two_link, DSMCGains.two_link_tuned(), dt, boundary_layer=0.05)
    fault = LossOfEffectiveness("joint2", schedule=Intermittent(0.5, on=0.5, off=0.5), factor=0.5)
    res = simulate(two_link, ctrl, Sinusoid.paper(), duration=2.0, dt=dt, faults=[fault])
    with FaultViewer(two_link) as viewer:
        assert viewer.url.startswith("http://127.0.0.1:")
        sched = viewer._cue_schedule(res)
        assert sched["faults"][0]["joint"] == "joint2"
        np.testing.assert_allclose(sched["faults"][0]["intervals"], [[0.5, 1.0], [1.5, 2.0]])
        path = viewer.save_html(res, tmp_path / "replay.html")
    html = path.read_text()
    assert "MeshCat.Viewer" in html and "ftc-pin-cue" in html
    # every scene command is inlined as a data: URI; nothing is fetched from a server
    assert "http://" not in html.split("<script>", 1)[0]
    cmds = _commands(html)
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    # a shared replay plays on open, and loops
    assert anim["options"] == {"play": True, "repetitions": float("inf")}
    # the axis triad (0.5 m, at the base) is hidden; the camera frames the arm's whole run
    hidden = [c for c in cmds if c["type"] == "set_property" and c["path"].endswith("/Axes")]
    assert hidden and hidden[-1]["value"] is False
    framing = json.loads(re.search(r"var f = (\{.*?\});", html).group(1))
    # the two links are 1 m each: the arm spans |x|, |z| <= 2 m around its base
    assert 1.0 <= framing["radius"] <= 2.5 and abs(framing["target"][0]) <= 2.0
    assert "viewer.controls.target.set" in html
    tracks = {}
    for a in anim["animations"]:
        for tr in a["clip"]["tracks"]:
            tracks.setdefault(tr["name"], []).append((a["path"], tr))
    assert {".position", ".quaternion", ".visible"} <= set(tracks)
    # the red copy of link 2 is switched on at 0.5 s and off at 1.0 s, on again at 1.5 s
    fps = anim["animations"][0]["clip"]["fps"]
    red = [tr for path, tr in tracks[".visible"] if path.endswith("fault/visuals/link2_0")]
    (track,) = red
    switches = [(k["time"] / fps, k["value"]) for k in track["keys"]]
    assert [v for _, v in switches[:4]] == [False, True, False, True]
    # within one animation frame of the fault schedule
    np.testing.assert_allclose([t for t, _ in switches[:4]], [0.0, 0.5, 1.0, 1.5], atol=1 / fps)


def test_minimum_jerk_path_and_limits(panda):
    ref = MinimumJerkPath(PANDA_WAYPOINTS, 2.5)
    q, v, a = ref.sample(np.array([0.0, 2.5, 5.0, 7.5, 9.0]))
    np.testing.assert_allclose(q[:4], PANDA_WAYPOINTS)
    np.testing.assert_allclose(v[:4], 0.0, atol=1e-12)
    check_reference_limits(panda, ref, ref.duration)
    with pytest.raises(
        FaultError,
        match=r"position on joint 'panda_joint4' is -0.0667\d* at t = 1.64 s, outside the limits",
    ):
        too_far = PANDA_WAYPOINTS.copy()
        too_far[1, 3] = 0.5
        check_reference_limits(panda, MinimumJerkPath(too_far, 2.5), 7.5)
    fast = MinimumJerk(PANDA_WAYPOINTS[0], PANDA_WAYPOINTS[1], duration=0.2)
    with pytest.raises(FaultError, match="velocity on joint"):
        check_reference_limits(panda, fast, 1.0)


def test_animate_command(tmp_path, capsys):
    import psutil

    from ftc_pin.cli import main

    me = psutil.Process()
    before = {c.pid for c in me.children(recursive=True)}
    out = tmp_path / "panda.html"
    args = ["animate", "--robot", "panda", "--meshes", "collision", "--out", str(out)]
    assert main([*args, "--no-autoplay", "--fps", "10"]) == 0
    assert out.stat().st_size > 500_000
    text = capsys.readouterr().out
    assert "wrote" in text and "press play in the Animations panel" in text
    # without --view no MeshCat server is started, and no (dead) address is printed
    assert "You can open the visualizer" not in text and "http://" not in text
    assert {c.pid for c in me.children(recursive=True)} == before
    (anim,) = [c for c in _commands(out.read_text()) if c["type"] == "set_animation"]
    assert anim["options"]["play"] is False
    assert load_robot("panda").nv == 7


def test_replay_autoplay_can_be_turned_off(two_link, tmp_path):
    from ftc_pin import ComputedTorquePD, CTCGains, Sinusoid, simulate
    from ftc_pin.viewer import FaultViewer

    dt = 1e-3
    ctrl = ComputedTorquePD(two_link, CTCGains.two_link(), dt)
    res = simulate(two_link, ctrl, Sinusoid.paper(), duration=0.5, dt=dt)
    with FaultViewer(two_link, live=False, ghost=False) as viewer:
        path = viewer.save_html(res, tmp_path / "r.html", autoplay=False, loop=False)
    (anim,) = [c for c in _commands(path.read_text()) if c["type"] == "set_animation"]
    assert anim["options"] == {"play": False, "repetitions": 1}
    with pytest.raises(FtcPinError, match="fps = 0"):
        viewer.save_html(res, tmp_path / "r.html", fps=0)


def _commands(html: str) -> list[dict]:
    """The MeshCat commands inlined in a replay, decoded."""
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)', html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]
