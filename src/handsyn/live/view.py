"""The live browser 3-D view of a run (``handsyn run --view``, ``handsyn view``): the person's hand and the robot's.

:class:`ViewSink` is a :class:`~handsyn.runtime.sinks.LatestOnlySink`: the loop's ``publish`` only leaves the frame
in a one-slot mailbox; the sink's worker thread draws the newest frame at most ``max_hz`` times a second, so a slow
browser (or many) drops view updates, never frames. Drawing is done by `viser <https://viser.studio>`_ (MIT): a
Python WebSocket server with a self-contained three.js client in its wheel (no CDN, works offline), any number of
browsers at once, each opening ``http://HOST:PORT/``.

What a browser shows, side by side (left the person, right the robot):

* the person's 21 world landmarks (MediaPipe, metres, origin near the hand's centre) as joints and bones, in the
  camera's axes turned so the camera looks along +y with z up;
* the robot's visible MuJoCo geoms as meshes, posed by forward kinematics of each frame's command on the view's own
  ``MjData`` (:class:`~handsyn.live.view_meshes.RobotMeshes`), turned so its palm faces as the person's does
  (smoothed, as the side-by-side video's palm camera does; the other side's hand is mirrored first);
* an arm + hand robot (the arm loop, ``handsyn run --robot iiwa_mitra --view``): the whole robot in its own axes
  (no palm turning), the person's arm as green segments scaled into the robot's frame from the robot's shoulder as
  the palm target is (:attr:`ArmFrameEvent.person_arm <handsyn.runtime.arm_loop.ArmFrameEvent>`) and the palm
  target; the person's hand beside it enlarged to the robot's size (the label says by how much);
* a panel: the gesture and its score, the per-finger mimicry (cosine of the person's and the robot's fingertip
  direction in the palm frame, :mod:`handsyn.robots.mimicry`), the loop's frames/s, per-stage latency (median /
  p99 over the last frames, from :attr:`FrameEvent.latency_ms <handsyn.runtime.sinks.FrameEvent.latency_ms>`) and
  the view's own update rate and drops.
"""
from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from handsyn.errors import HandsynError, InputError
from handsyn.hand.depth import DEPTH_GAIN, scale_depth
from handsyn.hand_topology import N_LANDMARKS
from handsyn.live.view_address import (DEFAULT_HOST, DEFAULT_PORT, ViewAddress, check_view_bind,
                                       parse_view_address)
from handsyn.live.view_meshes import RobotMeshes
from handsyn.live.view_proxy import TokenProxy
from handsyn.robots.mimicry import RobotFingerDirections, mimicry_cosines
from handsyn.runtime.sinks import FrameEvent, LatestOnlySink
from handsyn.sim.camera import PALM_TO_VIEWER, person_palm_axes

if TYPE_CHECKING:
    from handsyn.robots.spec import RobotSpec

__all__ = ["ViewSink", "ViewScene", "ViewFrame", "CAMERA_TO_VIEW", "HAND_BONES"]

# camera axes (x right, y down, z away from the camera) -> view axes (x right, y away, z up)
CAMERA_TO_VIEW = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
HAND_BONES = ((0, 1), (1, 2), (2, 3), (3, 4), (0, 5), (5, 6), (6, 7), (7, 8), (5, 9), (9, 10), (10, 11), (11, 12),
              (9, 13), (13, 14), (14, 15), (15, 16), (13, 17), (0, 17), (17, 18), (18, 19), (19, 20))
_DIGIT_RGB = {"thumb": (230, 80, 60), "index": (240, 170, 40), "middle": (80, 180, 80), "ring": (60, 140, 230),
              "pinky": (170, 90, 210), "palm": (120, 120, 120)}
_GAP = 0.04            # m between the two hands' bounding spheres
_PERSON_RADIUS = 0.11  # m, a hand's bounding sphere about its world-landmark origin
_PANEL_HZ = 4.0        # the panel's text is rewritten at most this often
_ARM_SEGMENTS = 8      # the arm loop's person: a shoulder line and three arm segments per arm, two arms


def _bone_digit(a: int, b: int) -> str:
    j = max(a, b)
    if a == 0 and b in (5, 17) or (a, b) in ((5, 9), (9, 13), (13, 17)):
        return "palm"
    return ("thumb", "index", "middle", "ring", "pinky")[(j - 1) // 4]


_BONE_RGB = np.array([[_DIGIT_RGB[_bone_digit(a, b)]] * 2 for a, b in HAND_BONES], dtype=np.uint8)
_JOINT_RGB = np.array([_DIGIT_RGB["palm"]] + [_DIGIT_RGB[d] for d in ("thumb", "index", "middle", "ring", "pinky")
                                               for _ in range(4)], dtype=np.uint8)
_BONE_A = np.array([a for a, _ in HAND_BONES])
_BONE_B = np.array([b for _, b in HAND_BONES])


def _quat_of(R: np.ndarray) -> np.ndarray:
    import mujoco

    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return q


class _Stat:
    """Median and p99 of the last ``n`` values."""

    def __init__(self, n: int = 300) -> None:
        self.values: deque[float] = deque(maxlen=n)

    def add(self, v: float) -> None:
        if math.isfinite(v):
            self.values.append(float(v))

    def text(self) -> str:
        if not self.values:
            return "-"
        a = np.fromiter(self.values, dtype=float)
        return f"{np.median(a):.2f} / {np.percentile(a, 99):.2f}"


@dataclass(frozen=True)
class ViewFrame:
    """What the view needs of one frame (small, sent to the view's process).

    Attributes
    ----------
    index : int
        Frame number of the run.
    t_ms : float
        Frame time, ms (NaN: none).
    command : ndarray (n_joints,)
        rad.
    world : ndarray (21, 3) or None
        The person's world landmarks, m (None: no hand).
    handedness : str or None
    gesture : str or None
    score : float or None
    ok : bool
        False: no hand (the robot holds).
    latency_ms : dict
    """

    index: int
    t_ms: float
    command: np.ndarray
    world: np.ndarray | None
    handedness: str | None
    gesture: str | None
    score: float | None
    ok: bool
    latency_ms: dict[str, float]
    person_arm: np.ndarray | None = None     # (n, 2, 3) m, robot frame: an arm + hand robot's person (arm loop)
    palm_targets: np.ndarray | None = None   # (k, 3) m, robot frame

    @classmethod
    def of(cls, event: FrameEvent) -> ViewFrame:
        hand = event.hands[0] if event.hands else None
        world = None
        if hand is not None:
            w = np.asarray(hand.world_landmarks, dtype=float)
            world = w.copy() if w.shape == (N_LANDMARKS, 3) and np.all(np.isfinite(w)) else None
        res = event.result
        return cls(int(event.index), float(event.frame.timestamp_ms), np.array(res.command, dtype=float), world,
                   getattr(hand, "handedness", None), res.gesture, getattr(res, "gesture_score", None),
                   bool(res.ok), dict(event.latency_ms), getattr(event, "person_arm", None),
                   getattr(event, "palm_targets", None))


class ViewScene:
    """The viser server and the scene every browser shows; :meth:`draw` one :class:`ViewFrame` (runs in the view's
    own process, :class:`ViewSink`)."""

    def __init__(self, spec: RobotSpec, mjcf: Any, address: ViewAddress, token: str | None,
                 trust_loopback: bool = True, title: str = "handsyn run") -> None:
        self.spec, self.mjcf = spec, mjcf
        self.address, self.token, self.trust_loopback, self.title = address, token, trust_loopback, title
        self.url = ""
        self.server: Any = None
        self.proxy: Any = None
        self.handled = 0
        self.dropped = 0
        self._lock = threading.Lock()
        self._latency: dict[str, _Stat] = {}
        self._view_ms = _Stat()
        self._arrivals: deque[tuple[float, int]] = deque(maxlen=90)
        self._last_panel = 0.0
        self._axes: np.ndarray | None = None   # smoothed person palm axes (camera axes)
        self._last_t: float | None = None
        self.max_clients = 0
        self.frames_drawn_with_hand = 0
        self.start()

    # ---- set-up -----------------------------------------------------------------------------------------------
    def start(self) -> None:
        spec = self.spec
        assert spec is not None
        self.meshes = RobotMeshes(spec, mjcf=self.mjcf)
        self._mimicry = self._mimicry_of(spec)
        self._layout()
        self._serve()
        try:
            self._build_scene()
        except BaseException:
            self._shutdown()
            raise

    def _mimicry_of(self, spec: RobotSpec) -> Any:
        if not spec.mimicry:
            return None
        try:     # its own kinematics on the view's private model: a second MjData, never the loop's
            return RobotFingerDirections(spec, kinematics=self.meshes.kin)
        except InputError:
            return None

    def _layout(self) -> None:
        """Where the two hands stand: the robot's palm-frame centre and radius at its safe posture."""
        m = self.meshes
        pos, quat = m.poses(self.spec.safe)
        lo, hi = m.bounds(pos, quat)
        palm = m.palm()
        if palm is not None:
            o, R = palm
            corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
            local = (corners - o) @ R
            self._robot_center_palm = (local.min(axis=0) + local.max(axis=0)) / 2
        self._robot_center_world = (lo + hi) / 2
        self._robot_radius = float(np.linalg.norm(hi - lo) / 2)
        # a robot much larger than a hand (an arm + hand robot): the person's hand is drawn enlarged beside it
        self._person_scale = max(1.0, self._robot_radius / (3 * _PERSON_RADIUS))
        self._person_radius = _PERSON_RADIUS * self._person_scale
        self._floor_z = -(hi[2] - lo[2]) / 2 if palm is None else -self._robot_radius   # the robot's feet
        self._person_at = np.array([-(self._person_radius + _GAP / 2), 0.0, 0.0])
        self._robot_at = np.array([self._robot_radius * 0.85 + _GAP / 2, 0.0, 0.0])

    def _serve(self) -> None:
        import viser

        a = self.address
        exposed = self.token is not None and (not a.loopback or not self.trust_loopback)
        inner_host, inner_port = ("127.0.0.1", 0) if exposed else (a.host, a.port)
        try:
            self.server = viser.ViserServer(host=inner_host, port=inner_port, verbose=False)
        except OSError as exc:
            raise InputError(f"--view {a.host}:{a.port}: cannot listen there: {exc}") from None
        if not exposed and self.server.get_port() != a.port:   # viser moves on to a free port; we do not
            self._shutdown()
            raise InputError(f"--view {a.host}:{a.port}: cannot listen there: the port is in use")
        if exposed:
            try:
                self.proxy = TokenProxy(a, ("127.0.0.1", int(self.server.get_port())), self.token or "",
                                        trust_loopback=self.trust_loopback)
                self.proxy.start()
            except BaseException:
                self._shutdown()
                raise
        self.url = a.url(self.token)

    def _build_scene(self) -> None:
        try:
            from viser import _messages
            self._messages: Any = _messages if hasattr(_messages, "SetPositionMessage") else None
        except ImportError:
            self._messages = None
        s = self.server
        s.scene.set_up_direction("+z")
        cam = getattr(s, "initial_camera", None)
        if cam is not None:      # where every browser's camera starts (and "reset view" goes back to)
            cam.position, cam.look_at = self._camera()
        k = self._person_scale
        s.scene.add_grid("/grid", width=0.8 * k, height=0.5 * k, cell_size=0.05 * k, plane="xy",
                         position=(0.0, 0.0, min(self._floor_z, -self._person_radius) - 0.02))
        s.scene.add_label("/person_label", "person" if k == 1.0 else f"person (hand x{k:.1f})",
                          position=tuple(self._person_at + [0.0, 0.0, 0.14 * k]))
        s.scene.add_label("/robot_label", f"robot {self.spec.name}",
                          position=tuple(self._robot_at + [0.0, 0.0, self._robot_radius + 0.03]))
        zeros = np.zeros((N_LANDMARKS, 3), dtype=np.float32)
        self._joints = s.scene.add_point_cloud("/person/joints", zeros, colors=_JOINT_RGB, point_size=0.009,
                                               point_shape="circle", point_shading="flat",
                                               position=tuple(self._person_at), scale=k)
        self._bones = s.scene.add_line_segments("/person/bones", np.zeros((len(HAND_BONES), 2, 3), np.float32),
                                                colors=_BONE_RGB, thickness=5.0, thickness_units="screen",
                                                position=tuple(self._person_at), scale=k)
        self._robot = s.scene.add_frame("/robot", show_axes=False)
        # an arm + hand robot's person: their arm, scaled into the robot's frame, and the palm target (arm loop)
        self._arm = s.scene.add_line_segments("/robot/person_arm", np.zeros((_ARM_SEGMENTS, 2, 3), np.float32),
                                              colors=(60, 220, 80), thickness=6.0, thickness_units="screen",
                                              visible=False)
        self._targets = s.scene.add_point_cloud("/robot/palm_targets", np.zeros((2, 3), np.float32),
                                                colors=(40, 200, 60), point_size=0.05, point_shape="circle",
                                                point_shading="flat", visible=False)
        pos, quat = self.meshes.poses(self.spec.safe)
        self._geoms = []
        for gm, p, q in zip(self.meshes.meshes, pos, quat):
            self._geoms.append(s.scene.add_mesh_simple(
                f"/robot/{gm.geom:03d}", gm.vertices, gm.faces, color=gm.rgb,
                opacity=None if gm.opacity >= 1.0 else gm.opacity, position=tuple(p), wxyz=tuple(q),
                cast_shadow=False, receive_shadow=False))
        self._sent_pos, self._sent_quat = pos.copy(), quat.copy()
        self._place_robot(self._robot_axes(None, None))
        # no share button, and no share tunnel even if a page asks: viser's "share URL" would relay the view through
        # an outside server, past the token and the loopback rule
        s.gui.configure_theme(control_width="medium", show_logo=False, show_share_button=False)
        s.request_share_url = lambda *args, **kwargs: None
        self._panel = s.gui.add_markdown(self._panel_text(None))
        s.on_client_connect(self._on_connect)

    def _camera(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """A camera in front of the two hands (looking along +y, a little from above): position, look-at."""
        span = self._robot_at[0] + self._robot_radius - (self._person_at[0] - self._person_radius)
        d = 1.1 * span           # both hands and the panel beside them
        mid = (self._robot_at + self._person_at) / 2 + np.array([0.25 * span, 0.0, 0.0])  # the panel is on the right
        return tuple(mid + np.array([0.0, -d, 0.15 * d])), tuple(mid)

    def _on_connect(self, client: Any) -> None:
        position, look_at = self._camera()
        client.camera.up_direction = (0.0, 0.0, 1.0)
        client.camera.position, client.camera.look_at = position, look_at
        with self._lock:
            self.max_clients = max(self.max_clients, len(self.server.get_clients()))

    # ---- per frame ------------------------------------------------------------------------------------------
    def draw(self, event: ViewFrame) -> None:
        """Draw one frame in every browser."""
        t0 = time.perf_counter()
        self._arrivals.append((t0, event.index))
        for k, v in event.latency_ms.items():
            self._latency.setdefault(k, _Stat()).add(float(v))
        world = event.world
        cmd = np.asarray(event.command, dtype=float)
        pos, quat = self.meshes.poses(cmd)
        t = event.t_ms / 1000.0 if math.isfinite(event.t_ms) else time.monotonic()
        dt = 1 / 30 if self._last_t is None else min(max(t - self._last_t, 0.0), 1.0)
        self._last_t = t
        axes = self._robot_axes(world, event.handedness, dt)
        cos = self._cosines(world, event.handedness, cmd) if world is not None else None
        # only the geoms that moved (a finger's links; the palm's stay put in the robot's frame): each property set
        # is one message to every browser
        moved = np.flatnonzero(np.any(np.abs(pos - self._sent_pos) > 2e-4, axis=1)
                               | np.any(np.abs(quat - self._sent_quat) > 2e-4, axis=1))
        self._sent_pos[moved], self._sent_quat[moved] = pos[moved], quat[moved]
        with self.server.atomic():
            for i in moved:
                self._set_pose(self._geoms[i], pos[i], quat[i])
            self._place_robot(axes)
            if world is not None:
                v = (world @ CAMERA_TO_VIEW.T).astype(np.float32)
                self._joints.points = v
                self._bones.points = np.stack([v[_BONE_A], v[_BONE_B]], axis=1)
                self._joints.visible = self._bones.visible = True
                self.frames_drawn_with_hand += 1
            else:
                self._joints.visible = self._bones.visible = False
            self._draw_arm(event)
        now = time.perf_counter()
        if now - self._last_panel >= 1.0 / _PANEL_HZ:
            self._last_panel = now
            self._panel.content = self._panel_text(event, cos)
        with self._lock:
            self.max_clients = max(self.max_clients, len(self.server.get_clients()))
        self.handled += 1
        self._view_ms.add((time.perf_counter() - t0) * 1e3)

    def _draw_arm(self, event: ViewFrame) -> None:
        """The arm loop's person arm (segments, padded to a fixed count) and palm targets, or hide them."""
        arm, tgt = event.person_arm, event.palm_targets
        if arm is not None and np.ndim(arm) == 3 and 0 < len(arm) <= _ARM_SEGMENTS:
            pad = np.repeat(arm[:1], _ARM_SEGMENTS - len(arm), axis=0)   # the first segment again: drawn once
            self._arm.points = np.concatenate([arm, pad]).astype(np.float32)
            self._arm.visible = True
        elif self._arm.visible:
            self._arm.visible = False
        if tgt is not None and np.ndim(tgt) == 2 and 0 < len(tgt) <= 2:
            self._targets.points = np.concatenate([tgt, tgt[-1:]])[:2].astype(np.float32)
            self._targets.visible = True
        elif self._targets.visible:
            self._targets.visible = False

    def _set_pose(self, handle: Any, p: np.ndarray, q: np.ndarray) -> None:
        """A node's position and orientation: two messages straight to viser's queue (its public setters cast and
        compare each value again, ~3x the cost on this per-frame path); the public setters where that is missing."""
        impl = getattr(handle, "_impl", None)
        queue = getattr(getattr(impl, "api", None), "_queue_scene_message", None)
        if queue is None or self._messages is None:
            handle.position, handle.wxyz = p, q
            return
        pt, qt = (float(p[0]), float(p[1]), float(p[2])), (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
        impl.position[:], impl.wxyz[:] = pt, qt
        queue(self._messages.SetPositionMessage(impl.name, pt))
        queue(self._messages.SetOrientationMessage(impl.name, qt))

    def _robot_axes(self, world: np.ndarray | None, handedness: str | None, dt: float = 1 / 30) -> np.ndarray:
        """The person's palm axes (camera axes) the robot's palm is turned to, smoothed over 0.15 s; the palm seen
        from the camera, fingers up, when no hand was ever seen."""
        target = None
        if world is not None and self.meshes.has_palm:
            target = person_palm_axes(world, handedness, self.spec.handedness,
                                      getattr(self._mimicry, "side_landmark", 17))
        if self._axes is None:
            self._axes = PALM_TO_VIEWER.copy() if target is None else target
        elif target is not None:
            import mujoco

            a = 1.0 - math.exp(-dt / 0.15)
            q, qt, v = _quat_of(self._axes), _quat_of(target), np.empty(3)
            mujoco.mju_subQuat(v, qt, q)
            mujoco.mju_quatIntegrate(q, v, a)
            R = np.empty(9)
            mujoco.mju_quat2Mat(R, q / np.linalg.norm(q))
            self._axes = R.reshape(3, 3)
        return self._axes

    def _place_robot(self, axes: np.ndarray) -> None:
        """The robot's frame in the view: its palm turned to ``axes``, its centre at its place."""
        palm = self.meshes.palm()
        if palm is None:
            M, c = np.eye(3), self._robot_center_world     # the model's own axes (MJCF z up, as the view's)
        else:
            o, R = palm
            M = CAMERA_TO_VIEW @ axes @ R.T
            c = o + R @ self._robot_center_palm
        self._set_pose(self._robot, self._robot_at - M @ c, _quat_of(M))

    def _cosines(self, world: np.ndarray, handedness: str | None, cmd: np.ndarray) -> np.ndarray | None:
        d = self._mimicry
        if d is None:
            return None
        try:
            person = d.person(scale_depth(world, DEPTH_GAIN), handedness)
            return mimicry_cosines(person, d.directions_of(d.points_at(cmd)))
        except (ValueError, ArithmeticError, InputError):
            return None

    def _fps(self) -> float:
        if len(self._arrivals) < 2:
            return 0.0
        (t0, i0), (t1, i1) = self._arrivals[0], self._arrivals[-1]
        return (i1 - i0) / (t1 - t0) if t1 > t0 else 0.0

    def _panel_text(self, event: ViewFrame | None, cos: np.ndarray | None = None) -> str:
        lines = [f"**{self.title}** — robot **{self.spec.name}**", ""]
        if event is None:
            return "\n".join(lines + ["waiting for frames ..."])
        if event.ok:
            g = event.gesture or "-"
            score = event.score
            lines.append(f"gesture **{g}**" + (f" ({score:.2f})" if score is not None else ""))
        else:
            lines.append("gesture: no hand (robot holds)")
        lines.append(f"frame {event.index}  ·  loop {self._fps():.1f} frames/s")
        lines.append("")
        if cos is not None and self._mimicry is not None:
            lines += ["| finger | mimicry cos |", "|---|---|"]
            lines += [f"| {name} | {c:+.2f} |" for name, c in zip(self._mimicry.digits, cos)]
            lines.append("")
        lines += ["| stage | ms median / p99 |", "|---|---|"]
        lines += [f"| {k} | {s.text()} |" for k, s in self._latency.items()]
        lines.append(f"| view draw | {self._view_ms.text()} |")
        lines.append("")
        lines.append(f"view: {self.handled} drawn, {self.dropped} dropped, "
                     f"{len(self.server.get_clients())} browser(s)")
        return "\n".join(lines)

    # ---- end -------------------------------------------------------------------------------------------------
    def _shutdown(self) -> None:
        if self.proxy is not None:
            self.proxy.stop()
            self.proxy = None
        if self.server is not None:
            try:
                self.server.stop()
            finally:
                self.server = None

    def close(self) -> dict[str, Any]:
        out = {"url": self.url, "max_clients": self.max_clients, "frames_with_hand_drawn": self.frames_drawn_with_hand,
               "drawn": self.handled, "dropped_in_view": self.dropped,
               "draw_ms_median": float(np.median(self._view_ms.values)) if self._view_ms.values else None}
        self._shutdown()
        return out


def _view_process(conn: Any, spec: Any, mjcf: Any, address: ViewAddress, token: str | None, trust_loopback: bool,
                  title: str) -> None:
    """The view's process: serve the scene, draw the newest frame the pipe holds, until told to stop."""
    import os
    import sys

    sys.stdout.flush()
    os.dup2(2, 1)     # viser prints a banner on stdout: keep the run's stdout (its --json report) clean
    try:
        scene = ViewScene(spec, mjcf, address, token, trust_loopback, title)
    except HandsynError as exc:
        conn.send(("error", str(exc)))
        return
    except Exception as exc:
        conn.send(("error", f"the live view could not start: {type(exc).__name__}: {exc}"))
        return
    conn.send(("ready", scene.url))
    report: dict[str, Any] = {}
    errors = 0
    try:
        while True:
            try:
                msg = conn.recv()
                while msg is not None and conn.poll():     # a newer frame waits: draw that one
                    msg = conn.recv()
                    scene.dropped += 1
            except (EOFError, OSError):
                break
            if msg is None:
                break
            try:
                scene.draw(msg)
            except Exception:      # one bad frame never ends the view
                errors += 1
    finally:
        report = scene.close()
        report["draw_errors"] = errors
        try:
            conn.send(("report", report))
        except (OSError, ValueError):
            pass


class ViewSink(LatestOnlySink):
    """The live 3-D view as a live output of the loop (``LoopConfig.sinks``), drawn by its own process.

    The loop's ``publish`` leaves the frame in the mailbox; the worker thread hands the newest one, as a small
    :class:`ViewFrame`, to the view's process at most ``max_hz`` times a second; that process runs the viser server,
    forward kinematics and the drawing, so the loop's interpreter never waits on them (in the loop's process the
    view's Python work held the loop's GIL: 11-17 % fewer frames/s; apart, 3 % without a browser and 7 % with
    headless Chromium rendering in software on the same 2 cores, the loop thread's CPU per frame unchanged;
    benchmarks/bench_view.py).

    Parameters
    ----------
    address : ViewAddress or str
        ``[HOST:]PORT`` to listen on (default ``127.0.0.1:8080``).
    token : str, optional
        Required of browsers off loopback (``?token=`` once, then a cookie); a host that is not loopback needs one.
    max_hz : float
        Most view updates a second; the frames between are dropped from the view (counted), never from the loop.
    trust_loopback : bool
        Loopback browsers need no token (False: they need it too; the tests check the token path this way).
    title : str
        First line of the panel.

    Attributes
    ----------
    url : str
        Where a browser opens the view (set when the sink opens).
    """

    name = "view"

    def __init__(self, address: ViewAddress | str = f"{DEFAULT_HOST}:{DEFAULT_PORT}", token: str | None = None,
                 max_hz: float = 15.0, trust_loopback: bool = True, title: str = "handsyn run") -> None:
        super().__init__()
        self.address = parse_view_address(address) if isinstance(address, str) else address
        check_view_bind(self.address, token)
        if not (isinstance(max_hz, (int, float)) and max_hz > 0 and math.isfinite(max_hz)):
            raise InputError(f"view: max_hz must be a positive number, got {max_hz!r}")
        self.token, self.trust_loopback, self.title = token, bool(trust_loopback), title
        self.max_hz = float(max_hz)
        self.url = ""
        self._proc: Any = None
        self._conn: Any = None
        self._last_send = 0.0

    def start(self) -> None:
        import multiprocessing as mp

        ctx = mp.get_context("spawn")    # never fork a process that runs MediaPipe and threads
        ours, theirs = ctx.Pipe(duplex=True)
        self._proc = ctx.Process(target=_view_process, name="handsyn-view", daemon=True,
                                 args=(theirs, self.spec, self.mjcf, self.address, self.token, self.trust_loopback,
                                       self.title))
        self._proc.start()
        theirs.close()
        self._conn = ours
        if not ours.poll(120.0):
            self._kill()
            raise InputError("the live view did not start within 120 s")
        try:
            kind, what = ours.recv()
        except (EOFError, OSError):
            self._kill()
            raise InputError("the live view's process ended while starting") from None
        if kind != "ready":
            self._kill()
            raise InputError(what)
        self.url = what

    def handle(self, event: FrameEvent) -> None:
        wait = self._last_send + 1.0 / self.max_hz - time.perf_counter()
        if wait > 0:          # pace the view: newer frames replace this one meanwhile (dropped)
            time.sleep(wait)
        self._last_send = time.perf_counter()
        self._conn.send(ViewFrame.of(event))

    def stop(self) -> dict[str, Any]:
        report: dict[str, Any] = {"url": self.url}
        if self._conn is None:
            return report
        try:
            self._conn.send(None)
            if self._conn.poll(10.0):
                kind, what = self._conn.recv()
                if kind == "report":
                    report.update(what)
        except (EOFError, OSError, ValueError):
            report["view_error"] = "the view's process ended early"
        self._kill()
        return report

    def _kill(self) -> None:
        if self._proc is not None:
            self._proc.join(timeout=5.0)
            if self._proc.is_alive():
                self._proc.terminate()
                self._proc.join(timeout=2.0)
            self._proc = None
        if self._conn is not None:
            self._conn.close()
            self._conn = None
