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

Security: a live viewer starts its own MeshCat server with *every* port (the ZMQ
port and the HTTP/WebSocket port the browser uses) bound to 127.0.0.1. meshcat
0.3.2's own server binds its HTTP port to all interfaces, so it is not used.
Another address is used only when given explicitly (``host=...``), with a
warning that the viewer is then reachable from the network. An existing server
can be used through ``zmq_url``. ``live=False`` starts no server at all: the
scene is kept in this process and :meth:`FaultViewer.save_html` writes it.
meshcat is imported lazily.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .exceptions import FtcPinError
from .meshcat_server import _is_loopback, _start_server, _stop, _Window, check_host

if TYPE_CHECKING:  # pragma: no cover
    from .robot.model import Robot
    from .sim.result import SimulationResult

__all__ = ["FaultViewer"]

FAULT_RGBA = (0.85, 0.1, 0.1, 1.0)
GHOST_RGBA = (0.55, 0.75, 1.0, 0.25)


def _import_meshcat():
    try:
        with warnings.catch_warnings():
            # meshcat 0.3.2 imports zmq.eventloop.ioloop, deprecated since pyzmq 17
            warnings.filterwarnings("ignore", category=DeprecationWarning, module="meshcat")
            warnings.filterwarnings("ignore", message=".*zmq.eventloop.ioloop")
            import meshcat  # noqa: F401
        import meshcat.animation  # noqa: F401
        import meshcat.geometry  # noqa: F401
        from pinocchio.visualize import MeshcatVisualizer
    except ImportError as exc:  # pragma: no cover - meshcat is a dependency
        raise ImportError("the ftc_pin viewer needs meshcat: pip install 'meshcat>=0.3.2'") from exc
    return meshcat, MeshcatVisualizer


#: the replay's on-screen cue: simulated time and the faulted joints, read from the
#: animation clock of the MeshCat viewer (`viewer.animator.time`, within the loop)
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
    try { t = viewer.animator.time; } catch (e) {}
    t = Math.min(Math.max(t, 0), s.duration);
    var lines = [s.robot + "   t = " + t.toFixed(2) + " s"];
    var any = false;
    s.faults.forEach(function (f) {
      f.intervals.forEach(function (iv) {
        if (t >= iv[0] && t < iv[1]) { lines.push("FAULT " + f.joint + ": " + f.what); any = true; }
      });
    });
    if (!any) lines.push("no active fault");
    (s.detections || []).forEach(function (d) {
      if (t >= d.time) { lines.push(d.text); }
    });
    el.textContent = lines.join("\\n");
    el.style.color = any ? "#ff8080" : "#ffffff";
    requestAnimationFrame(tick);
  }
  tick();
})();
</script>
"""


#: the replay's camera: a camera orbiting the robot's centre (MeshCat's default
#: camera orbits the world origin from 3 m away, so a small arm is a few pixels)
_CAMERA_HTML = """
<script>
(function () {
  var f = __FRAMING__;
  // MeshCat turns its scene by -90 deg about x (its z-up is three.js's y-up):
  // a camera outside the scene takes (x, y, z) as (x, z, -y)
  function three(v) { return [v[0], v[2], -v[1]]; }
  try {
    var T = MeshCat.THREE;
    var cam = new T.PerspectiveCamera(f.fov, 1, 0.01, 100);
    var p = three(f.position), t = three(f.target);
    cam.position.set(p[0], p[1], p[2]);
    viewer.set_camera(cam);
    viewer.controls.target.set(t[0], t[1], t[2]);
    viewer.controls.update();
    viewer.set_3d_pane_size();
    viewer.set_dirty();
  } catch (e) { console.warn("ftc-pin: could not frame the robot", e); }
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
        zmq_url: connect to a running ``meshcat-server`` instead of starting one.
        host: the address the viewer's own server listens on (every port).
            ``"127.0.0.1"`` by default; anything else makes the viewer reachable
            from the network and is warned about.
        live: ``False`` starts no server and opens no port: the scene stays in this
            process, for :meth:`save_html` (the ``ftc-pin animate`` default).
        ghost: show the reference as a translucent arm.
        meshes: ``"visual"`` or ``"collision"`` meshes for the arm.
        open: open the viewer in a browser (off by default: headless).
    """

    def __init__(
        self,
        robot: Robot,
        *,
        zmq_url: str | None = None,
        host: str = "127.0.0.1",
        live: bool = True,
        ghost: bool = True,
        meshes: str = "visual",
        open: bool = False,
    ) -> None:
        meshcat, MeshcatVisualizer = _import_meshcat()
        if not isinstance(host, str) or not host.strip():
            raise FtcPinError(f"host = {host!r}: expected an address such as '127.0.0.1'")
        if open and not live:
            raise FtcPinError("open=True needs a live viewer (live=True)")
        self._mc = meshcat
        self.robot = robot
        self.model = robot.model
        self.live = bool(live)
        # the arm in its own colours; the red fault copy and the ghost use the lighter
        # collision meshes where the URDF has them (a shared replay stays small)
        main = robot.geometry_model(meshes)
        light = robot.geometry_model("collision")
        if light.ngeoms == 0:
            light = main
        if not live:
            window = _Window(None, None)
        elif zmq_url is not None:
            window = _Window(zmq_url, None)
        else:
            check_host(host)
            if not _is_loopback(host):
                warnings.warn(
                    f"the MeshCat viewer listens on {host}: it is reachable from the network, "
                    "and anyone who can reach it can watch and drive the scene; "
                    "use host='127.0.0.1' (the default) to keep it on this machine",
                    UserWarning,
                    stacklevel=2,
                )
            proc, zurl, wurl = _start_server(host)
            try:
                window = _Window(zurl, wurl, proc)
            except BaseException:
                _stop(proc)
                raise
        self._window = window
        try:
            self.vis = meshcat.Visualizer(window=window)
            self.vis.delete()
            specs = [("robot", main, None), ("fault", light, FAULT_RGBA)]
            if ghost:
                specs.append(("ghost", light, GHOST_RGBA))
            self._layers: dict[str, tuple[object, pin.GeometryModel, list[tuple[str, int]]]] = {}
            for name, geom, color in specs:
                viz = MeshcatVisualizer(self.model, pin.GeometryModel(), geom)
                with contextlib.redirect_stdout(io.StringIO()):
                    viz.initViewer(viewer=self.vis, loadModel=False)
                viz.loadViewerModel(rootNodeName=name, visual_color=list(color) if color else None)
                names = [(g.name, int(g.parentJoint)) for g in geom.geometryObjects]
                self._layers[name] = (viz, geom, names)
            self.ghost = ghost
            for gname, _ in self._layers["fault"][2]:
                self.vis[f"fault/visuals/{gname}"].set_property("visible", False)
            # the 0.5 m axis triad at the origin hides a small arm; the grid stays
            self.vis["/Axes"].set_property("visible", False)
            self.frame_camera([self.robot.neutral()])
        except BaseException:
            window.close()
            raise
        if open:  # pragma: no cover - needs a browser
            window.open()

    # ---------------------------------------------------------------- basics
    @property
    def url(self) -> str:
        """The live viewer's address (http://127.0.0.1:PORT/static/)."""
        if self._window.web_url is None:
            raise FtcPinError("this viewer is not live (live=False): it has no address")
        return self._window.web_url

    @property
    def server_pid(self) -> int | None:
        """The process id of the MeshCat server this viewer started, if any."""
        proc = self._window.server_proc
        return None if proc is None else proc.pid

    def framing(self, qs: Sequence[np.ndarray], *, fov: float = 40.0) -> dict[str, object]:
        """Camera target and position that show the arm in every configuration of ``qs``.

        The target is the centre of the bounding box of the arm's frames and
        geometry origins; the camera looks along +y (an arm moving in the x-z plane
        is seen face-on), slightly from above, from far enough for the box's
        bounding sphere to fill most of the vertical field of view ``fov`` [deg].
        """
        data = self.model.createData()
        geom = self._layers["robot"][1]
        gdata = pin.GeometryData(geom)
        pts = []
        for q in qs:
            pin.framesForwardKinematics(self.model, data, self.robot.configuration(q))
            pin.updateGeometryPlacements(self.model, data, geom, gdata)
            # copies: Pinocchio's translations are views into data that the next q overwrites
            pts.extend(np.array(f.translation, dtype=float) for f in data.oMf)
            pts.extend(np.array(m.translation, dtype=float) for m in gdata.oMg)
        pts = np.asarray(pts, dtype=float)
        pts = pts[np.isfinite(pts).all(axis=1)]
        lo, hi = (pts.min(axis=0), pts.max(axis=0)) if len(pts) else (-np.ones(3), np.ones(3))
        centre = 0.5 * (lo + hi)
        # links have thickness: pad the box of their origins
        radius = 0.5 * float(np.linalg.norm(hi - lo)) + 0.05
        radius = max(radius, 0.1)
        dist = 1.15 * radius / math.sin(math.radians(fov) / 2)
        elev = math.radians(15.0)
        direction = np.array([0.0, -math.cos(elev), math.sin(elev)])
        return {
            "target": [float(x) for x in centre],
            "position": [float(x) for x in centre + dist * direction],
            "fov": float(fov),
            "radius": radius,
        }

    def frame_camera(self, qs: Sequence[np.ndarray]) -> dict[str, object]:
        """Point the live view's camera at the arm (configurations ``qs``).

        MeshCat's camera orbits the world origin, so the live view looks at the
        origin from the distance that shows the arm; a saved replay also orbits
        the arm's centre (see :meth:`save_html`).
        """
        f = self.framing(qs)
        # MeshCat's default camera looks along -x; turn it to look along +y, so that an
        # arm moving in the x-z plane (the paper's two-link arm) is seen face-on
        self.vis["/Cameras/default"].set_transform(_rot_z(-np.pi / 2))
        target, position = np.asarray(f["target"]), np.asarray(f["position"])
        # the farthest point of the arm's sphere from the origin, seen with a 75 deg fov
        reach = float(np.linalg.norm(target)) + float(f["radius"])
        dist = 1.15 * reach / math.sin(math.radians(75.0) / 2)
        d = position - target
        d /= np.linalg.norm(d)
        # in the camera's parent frame (rotated: world = Rz(-90) Rx(90) local):
        # local (a, b, c) is world (-c, -a, b)
        local = dist * np.array([-d[1], d[2], -d[0]])
        self.vis["/Cameras/default/rotated/<object>"].set_property("position", local.tolist())
        return f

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

    def _cue_schedule(self, result: SimulationResult, diagnosis=None) -> dict[str, object]:
        """Fault intervals per joint, and the diagnosis' detections, for the on-screen cue."""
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
        detections = []
        for ev in getattr(diagnosis, "events", ()) if diagnosis is not None else ():
            names = ev.names or tuple(self.robot.joint_names[j] for j in ev.joints)
            parts = []
            for i, name in enumerate(names):
                kind = ev.kinds[i] if ev.kinds else ev.kind
                sym = "e^" if kind == "loss_of_effectiveness" else kind
                parts.append(f"{name} ({sym} = {ev.estimate[i]:.2f})")
            detections.append(
                {
                    "time": float(ev.time),
                    "text": f"detected at {ev.time:.2f} s: " + ", ".join(parts),
                }
            )
        return {
            "duration": float(result.t[-1]),
            "faults": faults,
            "robot": self.robot.name,
            "detections": detections,
        }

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
        if self._window.zmq_socket is None:
            raise FtcPinError("this viewer is not live (live=False): use save_html instead")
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
        autoplay: bool = True,
        loop: bool = True,
        diagnosis=None,
    ) -> Path:
        """Write the run as one self-contained HTML file that plays offline.

        With a :class:`~ftc_pin.diagnosis.Diagnosis` of the run (``diagnosis=``),
        the overlay also shows each detection from its time on, e.g.
        "detected at 3.04 s: panda_joint2 (e^ = 0.49)".

        The replay plays as soon as it is opened and loops (``autoplay=False``: it
        waits for "play" in MeshCat's Animations panel; ``loop=False``: it plays
        once). The camera orbits the arm's centre, from far enough to show the arm
        through the whole run.
        """
        if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
            raise FtcPinError(f"fps = {fps!r}: expected a finite number > 0")
        anim = self.animation(result, fps=fps)
        self.display(result.q[0], result.q_ref[0], tuple(j - 1 for j in self._faulted(result, 0)))
        self.vis.set_animation(anim, play=bool(autoplay), repetitions=math.inf if loop else 1)
        step = max(1, len(result.t) // 60)
        qs = list(result.q[::step]) + list(result.q_ref[::step])
        framing = self.frame_camera(qs)
        html = self._window.get_scene()
        cue = _CUE_HTML.replace("__SCHEDULE__", json.dumps(self._cue_schedule(result, diagnosis)))
        camera = _CAMERA_HTML.replace("__FRAMING__", json.dumps(framing))
        html = html.replace("</body>", camera + cue + "\n</body>", 1)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(html, encoding="utf-8")
        return path

    def close(self) -> None:
        """Stop the MeshCat server this viewer started (if it started one)."""
        self._window.close()

    def __enter__(self) -> FaultViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
