"""MeshCat view of a simulation: the arm, its reference as a ghost, and the fault.

- the robot's visual geometry is loaded through Pinocchio's MeshCat support;
- the faulted joints' child links turn red while their fault is active (and
  back when an intermittent fault is off);
- the reference pose is a translucent ghost arm;
- the HTML replay shows the simulated time and the faulted joints on screen
  (a live view prints them to the console as they change);
- :meth:`FaultViewer.play` plays a result live at real time (or another speed);
- :meth:`FaultViewer.save_html` writes the whole run as one self-contained HTML
  file with a MeshCat animation, which plays offline in any browser.

The MeshCat server is started on 127.0.0.1 (MeshCat's default), or an existing
one is used through ``zmq_url``. meshcat is imported lazily.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .exceptions import FtcPinError

if TYPE_CHECKING:  # pragma: no cover
    from .robot.model import Robot
    from .sim.result import SimulationResult

__all__ = ["FaultViewer"]

FAULT_RGBA = (0.85, 0.1, 0.1, 1.0)
GHOST_RGBA = (0.55, 0.75, 1.0, 0.25)


def _import_meshcat():
    try:
        import meshcat  # noqa: F401
        import meshcat.animation  # noqa: F401
        import meshcat.geometry  # noqa: F401
        from pinocchio.visualize import MeshcatVisualizer
    except ImportError as exc:  # pragma: no cover - meshcat is a dependency
        raise ImportError("the ftc_pin viewer needs meshcat: pip install 'meshcat>=0.3.2'") from exc
    return meshcat, MeshcatVisualizer


#: the replay's on-screen cue: simulated time and the faulted joints, read from the
#: animation clock of the MeshCat viewer (`viewer.animator.mixer.time`)
_CUE_HTML = """
<div id="ftc-pin-cue" style="position:fixed;left:12px;top:12px;z-index:10;padding:8px 12px;
  border-radius:6px;background:rgba(0,0,0,0.65);color:#fff;font:15px/1.4 monospace;
  white-space:pre;pointer-events:none"></div>
<script>
(function () {
  var s = __SCHEDULE__;
  var el = document.getElementById("ftc-pin-cue");
  function tick() {
    var t = 0;
    try { t = viewer.animator.mixer.time; } catch (e) {}
    t = Math.min(Math.max(t, 0), s.duration);
    var lines = [s.robot + "   t = " + t.toFixed(2) + " s"];
    var any = false;
    s.faults.forEach(function (f) {
      f.intervals.forEach(function (iv) {
        if (t >= iv[0] && t < iv[1]) { lines.push("FAULT " + f.joint + ": " + f.what); any = true; }
      });
    });
    if (!any) lines.push("no active fault");
    el.textContent = lines.join("\\n");
    el.style.color = any ? "#ff8080" : "#ffffff";
    requestAnimationFrame(tick);
  }
  tick();
})();
</script>
"""


def _rot_z(angle: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = pin.utils.rotate("z", angle)
    return T


class FaultViewer:
    """A MeshCat scene for one robot: the arm, a red copy for faults, and a ghost.

    Args:
        robot: the arm (its visual geometry is loaded now).
        zmq_url: connect to a running ``meshcat-server``; ``None`` starts one on
            127.0.0.1.
        ghost: show the reference as a translucent arm.
        open: open the viewer in a browser (off by default: headless).
    """

    def __init__(
        self,
        robot: Robot,
        *,
        zmq_url: str | None = None,
        ghost: bool = True,
        meshes: str = "visual",
        open: bool = False,
    ) -> None:
        meshcat, MeshcatVisualizer = _import_meshcat()
        self._mc = meshcat
        self.robot = robot
        self.model = robot.model
        # the arm in its own colours; the red fault copy and the ghost use the lighter
        # collision meshes where the URDF has them (a shared replay stays small)
        main = robot.geometry_model(meshes)
        light = robot.geometry_model("collision")
        if light.ngeoms == 0:
            light = main
        self.vis = meshcat.Visualizer(zmq_url=zmq_url)
        self.vis.delete()
        specs = [("robot", main, None), ("fault", light, FAULT_RGBA)]
        if ghost:
            specs.append(("ghost", light, GHOST_RGBA))
        self._layers: dict[str, tuple[object, pin.GeometryModel, list[tuple[str, int]]]] = {}
        for name, geom, color in specs:
            viz = MeshcatVisualizer(self.model, pin.GeometryModel(), geom)
            viz.initViewer(viewer=self.vis, loadModel=False)
            viz.loadViewerModel(rootNodeName=name, visual_color=list(color) if color else None)
            names = [(g.name, int(g.parentJoint)) for g in geom.geometryObjects]
            self._layers[name] = (viz, geom, names)
        self.ghost = ghost
        for gname, _ in self._layers["fault"][2]:
            self.vis[f"fault/visuals/{gname}"].set_property("visible", False)
        # MeshCat's default camera looks along -x; turn it to look along +y, so that an
        # arm moving in the x-z plane (the paper's two-link arm) is seen face-on
        self.vis["/Cameras/default"].set_transform(_rot_z(-np.pi / 2))
        if open:  # pragma: no cover - needs a browser
            self.vis.open()

    # ---------------------------------------------------------------- basics
    @property
    def url(self) -> str:
        """The viewer's address (http://127.0.0.1:PORT/static/)."""
        return self.vis.url()

    def _geometry_transforms(self, layer: str, q: np.ndarray) -> list[np.ndarray]:
        from pinocchio.visualize.meshcat_visualizer import applyScalingOnHomegeneousTransform

        viz, geom, _ = self._layers[layer]
        pin.forwardKinematics(self.model, viz.data, self.robot.configuration(q))
        pin.updateGeometryPlacements(self.model, viz.data, geom, viz.visual_data)
        return [
            applyScalingOnHomegeneousTransform(viz.visual_data.oMg[i].homogeneous, g.meshScale)
            for i, g in enumerate(geom.geometryObjects)
        ]

    def _visibility(self, faulted_joints: set[int]) -> list[tuple[str, bool]]:
        """(node, visible) for every geometry of the arm and of its red copy."""
        out = []
        for gname, joint in self._layers["robot"][2]:
            out.append((f"robot/visuals/{gname}", joint not in faulted_joints))
        for gname, joint in self._layers["fault"][2]:
            out.append((f"fault/visuals/{gname}", joint in faulted_joints))
        return out

    @staticmethod
    def _faulted(result: SimulationResult, k: int) -> frozenset[int]:
        """Pinocchio joint ids (1-based) faulted at sample k."""
        return frozenset(int(i) + 1 for i in np.flatnonzero(result.fault_active[k]))

    def _cue_schedule(self, result: SimulationResult) -> dict[str, object]:
        """Fault intervals per joint, for the replay's on-screen cue."""
        faults = []
        for j, name in enumerate(self.robot.joint_names):
            active = np.asarray(result.fault_active[:, j], dtype=np.int8)
            if not active.any():
                continue
            edges = np.flatnonzero(np.diff(np.concatenate(([0], active, [0]))))
            t = np.append(result.t, result.t[-1] + result.dt)
            intervals = [[float(t[a]), float(t[b])] for a, b in zip(edges[::2], edges[1::2])]
            kinds = []
            for f in result.faults:
                if self.robot.joint_index(f.joint) == j:
                    factor = getattr(f, "factor", None)
                    kinds.append(
                        type(f).__name__ + (f" e = {factor:g}" if factor is not None else "")
                    )
            faults.append({"joint": name, "what": ", ".join(kinds), "intervals": intervals})
        return {"duration": float(result.t[-1]), "faults": faults, "robot": self.robot.name}

    # ------------------------------------------------------------------ show
    def display(
        self, q: np.ndarray, q_ref: np.ndarray | None = None, faulted: Sequence[int] = ()
    ) -> None:
        """Show one configuration (joint coordinates), its reference and faulted joints."""
        q = np.asarray(q, dtype=float)
        for layer in ("robot", "fault"):
            for (gname, _), T in zip(self._layers[layer][2], self._geometry_transforms(layer, q)):
                self.vis[f"{layer}/visuals/{gname}"].set_transform(T)
        for node, on in self._visibility({j + 1 for j in faulted}):
            self.vis[node].set_property("visible", on)
        if self.ghost and q_ref is not None:
            Tr = self._geometry_transforms("ghost", np.asarray(q_ref, dtype=float))
            for (gname, _), T in zip(self._layers["ghost"][2], Tr):
                self.vis[f"ghost/visuals/{gname}"].set_transform(T)

    def play(self, result: SimulationResult, *, speed: float = 1.0, fps: float = 30.0) -> None:
        """Play a result live: real time at ``speed = 1``."""
        if not (speed > 0 and fps > 0):
            raise FtcPinError(f"speed = {speed!r} and fps = {fps!r}: expected values > 0")
        step = max(1, int(round(speed / (fps * result.dt))))
        t0 = time.perf_counter()
        last = None
        for k in range(0, len(result.t), step):
            faulted = tuple(j - 1 for j in self._faulted(result, k))
            self.display(result.q[k], result.q_ref[k], faulted)
            if faulted != last:
                names = ", ".join(self.robot.joint_names[j] for j in faulted) or "none"
                print(f"t = {result.t[k]:7.3f} s  faulted joints: {names}", flush=True)
                last = faulted
            wait = t0 + result.t[k] / speed - time.perf_counter()
            if wait > 0:
                time.sleep(wait)

    # -------------------------------------------------------------- record
    def animation(self, result: SimulationResult, *, fps: float = 30.0):
        """The whole result as a ``meshcat.animation.Animation``.

        Frames are taken every ``round(1 / (fps dt))`` samples, and the frame rate
        is set so that animation time equals simulated time.
        """
        step = max(1, int(round(1.0 / (fps * result.dt))))
        anim = self._mc.animation.Animation(default_framerate=1.0 / (step * result.dt))
        layers = ["robot", "fault"] + (["ghost"] if self.ghost else [])
        prev_faulted = None
        for frame, k in enumerate(range(0, len(result.t), step)):
            faulted = self._faulted(result, k)
            with anim.at_frame(self.vis, frame) as f:
                for layer in layers:
                    q = result.q_ref[k] if layer == "ghost" else result.q[k]
                    Ts = self._geometry_transforms(layer, q)
                    for (gname, _), T in zip(self._layers[layer][2], Ts):
                        f[f"{layer}/visuals/{gname}"].set_transform(T)
                if faulted != prev_faulted:
                    for path, on in self._visibility(set(faulted)):
                        f[path].set_property("visible", "boolean", on)
            prev_faulted = faulted
        return anim

    def save_html(
        self,
        result: SimulationResult,
        path: str | Path,
        *,
        fps: float = 30.0,
        autoplay: bool = False,
    ) -> Path:
        """Write the run as one self-contained HTML file that plays offline.

        Open it in a browser and press play in the Animations panel (or pass
        ``autoplay=True``).
        """
        anim = self.animation(result, fps=fps)
        self.display(result.q[0], result.q_ref[0], tuple(j - 1 for j in self._faulted(result, 0)))
        self.vis.set_animation(anim, play=autoplay)
        html = self.vis.static_html()
        cue = _CUE_HTML.replace("__SCHEDULE__", json.dumps(self._cue_schedule(result)))
        html = html.replace("</body>", cue + "\n</body>", 1)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(html, encoding="utf-8")
        return path

    def close(self) -> None:
        """Stop the MeshCat server this viewer started (if it started one)."""
        proc = getattr(self.vis.window, "server_proc", None)
        if proc is not None and proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=5)
            except Exception:  # pragma: no cover
                proc.kill()
        sock = getattr(self.vis.window, "zmq_socket", None)
        if sock is not None:
            sock.close(linger=0)

    def __enter__(self) -> FaultViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
