"""The render camera of a robot hand: the robot's palm seen as the person's camera sees the person's palm.

MediaPipe landmarks are in camera-aligned axes (x right, y down, z away from the camera), so the person's palm
frame (:func:`handsyn.robots.palm_frame` of landmarks 0, 5, 9 and the side knuckle) is known in camera axes each
frame. :class:`PalmCamera` keeps a smoothed copy of it and places a camera so that the robot's palm frame (the
same construction on the points of the YAML's ``mimicry.palm`` block) has those axes in the camera: palm or back
towards the viewer, fingers in the same image direction as in the video, the roll included. Without a hand it
returns, after a short hold, to the default view: palm to the viewer, fingers up. The distance is set from the
robot's own size (the bounding sphere of its palm and digit points at the open posture), so every hand is framed
the same.

:func:`add_studio` then lights the scene from the camera (a key light, a fill and ambient) and puts a plain light
backdrop behind the hand, so dark links stand out whatever the view.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

from handsyn.mujoco_gl import configure_gl

configure_gl()
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from handsyn.errors import InputError  # noqa: E402
from handsyn.hand_topology import N_LANDMARKS  # noqa: E402
from handsyn.robots.kinematics import palm_frame  # noqa: E402
from handsyn.robots.spec import RobotSpec  # noqa: E402

if TYPE_CHECKING:
    from handsyn.capture.observation import HandObservation

__all__ = ["PALM_TO_VIEWER", "BACKDROP_RGB", "PalmCamera", "person_palm_axes", "camera_landmarks", "add_studio",
           "exposure_for", "model_albedo"]

#: The default view, as palm axes (columns x, y, z) in camera axes: palm normal towards the viewer (-z), fingers
#: up (-y), x (towards the index) to the image right, as a right hand held up to a camera.
PALM_TO_VIEWER = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])

_PALM_POINTS = ("wrist", "index", "middle", "side")
BACKDROP_RGB = (0.8, 0.82, 0.86)   # light blue-grey: dark (menagerie) and light (mitra) links both show


def person_palm_axes(landmarks: np.ndarray, handedness: str | None = None, robot_handedness: str | None = None,
                     side: int = 17) -> np.ndarray | None:
    """The person's palm axes in camera axes, or None for a missing or degenerate hand.

    Parameters
    ----------
    landmarks : array (21, 3)
        One hand in camera-aligned axes (x right, y down, z away), any common unit: MediaPipe world landmarks, or
        image landmarks in pixels ``(x * width, y * height, z * width)``.
    handedness, robot_handedness : str, optional
        A hand of the other side than the robot is mirrored (x -> -x) first, as the mimicry measure does: the robot
        then shows the mirror image of the person's hand, its palm where the person's palm is.
    side : int
        Landmark of the palm frame's side knuckle (17 pinky MCP, or 13 ring MCP).

    Returns
    -------
    ndarray (3, 3) or None
        Columns: palm x (towards the index), y (wrist to middle knuckle), z (palm normal) in camera axes.
    """
    lm = np.asarray(landmarks, dtype=float)
    if lm.shape != (N_LANDMARKS, 3) or not np.all(np.isfinite(lm[[0, 5, 9, side]])):
        return None
    if handedness and robot_handedness and handedness.lower() != robot_handedness.lower():
        lm = lm * np.array([-1.0, 1.0, 1.0])
    with np.errstate(invalid="ignore", divide="ignore"):
        R = palm_frame(lm[0], lm[5], lm[9], lm[side])
    return R if np.all(np.isfinite(R)) else None


def camera_landmarks(observation: HandObservation) -> np.ndarray:
    """A detected hand's image landmarks in camera-aligned pixels (21, 3): ``(x * width, y * height, z * width)``.

    The image landmarks, not the world ones: their x and y are where the hand is in the picture, so the robot's
    fingers point where the person's do in the video (MediaPipe's world landmarks tilt the palm by 18 deg median
    on a fist pointed at the camera, samples_gesture_test_video).
    """
    w, h = observation.image_width, observation.image_height
    return np.asarray(observation.landmarks, dtype=float) * np.array([w, h, w], dtype=float)


def _quat(R: np.ndarray) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return q


def _mat(q: np.ndarray) -> np.ndarray:
    m = np.empty(9)
    mujoco.mju_quat2Mat(m, q)
    return m.reshape(3, 3)


class PalmCamera:
    """A camera that shows a robot hand's palm as the person's camera shows the person's.

    Parameters
    ----------
    spec : RobotSpec
        A robot whose YAML has a ``mimicry.palm`` block (wrist, index, middle, side points).
    model, data : mujoco.MjModel, mujoco.MjData
        The simulated robot; ``data`` is read (never written) by :meth:`pose`. Its posture when the camera is made
        (the open, safe posture) sets the framing.
    time_constant : float
        Smoothing of the person's palm axes, s (exponential, on the rotation): MediaPipe's frame-to-frame wobble
        of a few degrees does not shake the picture.
    hold : float
        Seconds the last hand's view is kept when the hand is lost, before turning back to the default view.
    fill : float
        Fraction of the image height the robot's bounding sphere spans.

    Attributes
    ----------
    axes : ndarray (3, 3)
        The smoothed palm axes in camera axes that :meth:`pose` shows (columns x, y, z).
    center : ndarray (3,)
        The point looked at, in the robot's palm frame (m from the wrist point).
    radius : float
        The robot's bounding sphere, m.
    """

    def __init__(self, spec: RobotSpec, model: mujoco.MjModel, data: mujoco.MjData, time_constant: float = 0.15,
                 hold: float = 0.5, fill: float = 0.85) -> None:
        palm = (spec.mimicry or {}).get("palm")
        if not isinstance(palm, dict) or set(palm) != set(_PALM_POINTS):
            raise InputError(f"robot {spec.name!r}: the palm camera needs mimicry.palm with "
                             f"{', '.join(_PALM_POINTS)} in {spec.source}")
        self.spec = spec
        self.model = model
        self.time_constant = float(time_constant)
        self.hold = float(hold)
        self.side = int(palm["side"].get("landmark", 17))
        points = [palm[k] for k in _PALM_POINTS]
        for f in ((spec.mimicry or {}).get("fingers") or {}).values():
            points += [f["base"], f["tip"]]
        self._bodies = np.array([self._body(p["body"]) for p in points])
        self._offsets = np.array([np.asarray(p.get("offset", (0.0, 0.0, 0.0)), dtype=float) for p in points])
        o, R = self.robot_palm(data)
        local = (self._points(data) - o) @ R          # every point in palm coordinates
        lo, hi = local.min(axis=0), local.max(axis=0)
        self.center = (lo + hi) / 2
        self.radius = float(np.max(np.linalg.norm(local - self.center, axis=1))) + 0.015   # + a link's thickness
        fovy = math.radians(float(model.vis.global_.fovy))
        self.distance = self.radius / (float(fill) * math.sin(fovy / 2))
        self.axes = PALM_TO_VIEWER.copy()
        self._lost_for = math.inf

    def _body(self, name: str) -> int:
        i = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, str(name))
        if i < 0:
            raise InputError(f"{self.spec.source}: mimicry names body {name!r}, which the MJCF does not have")
        return i

    def _points(self, data: mujoco.MjData) -> np.ndarray:
        return data.xpos[self._bodies] + np.einsum("nij,nj->ni", data.xmat[self._bodies].reshape(-1, 3, 3),
                                                   self._offsets)

    def robot_palm(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """The robot's palm frame in world axes: origin (3,) m (the wrist point) and axes (3, 3), columns x, y, z."""
        p = self._points(data)[:4]
        return p[0], palm_frame(p[0], p[1], p[2], p[3])

    def reset(self) -> None:
        """Back to the default view at once."""
        self.axes = PALM_TO_VIEWER.copy()
        self._lost_for = math.inf

    def update(self, landmarks: np.ndarray | None, handedness: str | None = None, dt: float = 1 / 30) -> np.ndarray:
        """Follow the person's palm one frame (``dt`` s); returns the smoothed palm axes (3, 3) in camera axes.

        ``landmarks`` (21, 3) in camera-aligned axes (see :func:`person_palm_axes`), or None when no hand is seen.
        """
        target = None if landmarks is None else person_palm_axes(landmarks, handedness, self.spec.handedness,
                                                                  self.side)
        dt = max(float(dt), 0.0)
        if target is None:
            self._lost_for += dt
            if self._lost_for <= self.hold:
                return self.axes
            target = PALM_TO_VIEWER
        else:
            self._lost_for = 0.0
        a = 1.0 - math.exp(-dt / self.time_constant) if self.time_constant > 0 else 1.0
        q, qt = _quat(self.axes), _quat(target)
        v = np.empty(3)
        mujoco.mju_subQuat(v, qt, q)      # the rotation from the current axes to the target, as a rotation vector
        mujoco.mju_quatIntegrate(q, v, a)
        self.axes = _mat(q / np.linalg.norm(q))
        return self.axes

    def camera_axes(self, data: mujoco.MjData) -> np.ndarray:
        """The camera's axes in world axes (3, 3), columns x (image right), y (image down), z (forward)."""
        return self.robot_palm(data)[1] @ self.axes.T

    def pose(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Camera position (3,) m, forward (3,) and up (3,) unit vectors in world axes for the robot's state."""
        o, R = self.robot_palm(data)
        M = R @ self.axes.T
        target = o + R @ self.center
        forward, up = M[:, 2], -M[:, 1]
        return target - self.distance * forward, forward, up

    def apply(self, scene: mujoco.MjvScene, data: mujoco.MjData) -> None:
        """Set the scene's (mono and stereo) GL cameras to :meth:`pose` (after ``mjv_updateScene``)."""
        pos, forward, up = self.pose(data)
        for cam in scene.camera:
            cam.pos[:], cam.forward[:], cam.up[:] = pos, forward, up


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def model_albedo(model: mujoco.MjModel) -> float:
    """Median luminance (0-1) of the colours of the geoms a render shows (groups 0-2), material colour first."""
    shown = np.flatnonzero(model.geom_group < 3)
    if shown.size == 0:
        return 0.5
    rgba = model.geom_rgba[shown].copy()
    mat = model.geom_matid[shown]
    rgba[mat >= 0] = model.mat_rgba[mat[mat >= 0]]
    return float(np.median(rgba[:, :3] @ np.array([0.299, 0.587, 0.114])))


def add_studio(scene: mujoco.MjvScene, behind: float, exposure: float = 1.0) -> None:
    """Light the scene from its camera and put a plain light backdrop ``behind`` m in front of the camera.

    The same studio for every robot, whatever the view: the model's own lights and floors are left out; a
    headlight (ambient and a little diffuse), a key light from above left of the camera and a dimmer fill from the
    right, all scaled by ``exposure`` (more light for a dark hand: :func:`exposure_for`). No light casts shadows
    (software GL: shadows cost most of a frame). The backdrop's colour is :data:`BACKDROP_RGB` at any exposure.
    """
    cam = scene.camera[0]
    pos, forward, up = np.array(cam.pos), _unit(np.array(cam.forward)), _unit(np.array(cam.up))
    right = np.cross(forward, up)
    scene.nlight = 0
    rig = [(forward, 0.25, 0.3),                                 # head: ambient + a little diffuse
           (forward - 0.6 * up + 0.5 * right, 0.5, 0.0),         # key: from above left
           (forward + 0.2 * up - 0.8 * right, 0.25, 0.0)]        # fill: from the right
    lit = 0.0                                                     # what lights a surface facing the camera
    for direction, diffuse, ambient in rig:
        light = scene.lights[scene.nlight]
        d = _unit(direction)
        light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
        light.headlight = 0
        light.castshadow = 0
        light.dir[:] = d
        light.pos[:] = pos - d
        light.diffuse[:] = diffuse * exposure
        light.ambient[:] = ambient * exposure
        light.specular[:] = 0.25
        light.intensity = 0.0
        light.attenuation[:] = (1.0, 0.0, 0.0)
        light.cutoff, light.exponent = 180.0, 0.0
        light.id, light.texid = -1, -1
        scene.nlight += 1
        lit += exposure * (ambient + diffuse * float(d @ forward))
    for i in range(scene.ngeom):   # a floor (mitra.xml's) would stand between a turned camera and the hand
        if scene.geoms[i].type == mujoco.mjtGeom.mjGEOM_PLANE:
            scene.geoms[i].rgba[3] = 0.0
    if scene.ngeom >= scene.maxgeom:
        return
    g = scene.geoms[scene.ngeom]
    M = np.column_stack([right, -up, forward])     # the backdrop faces the camera
    rgba = np.append(np.clip(np.array(BACKDROP_RGB) / max(lit, 1e-6), 0.0, 1.0), 1.0).astype(np.float32)
    mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_BOX, np.array([50.0 * behind, 50.0 * behind, 1e-4]),
                        pos + forward * behind, M.ravel(), rgba)
    g.specular = 0.0
    g.castshadow = 0
    g.category = mujoco.mjtCatBit.mjCAT_DECOR
    scene.ngeom += 1


def exposure_for(model: mujoco.MjModel) -> float:
    """Light scale for a model: about 0.5 / its albedo (:func:`model_albedo`), within 0.75-1.6."""
    return float(np.clip(0.5 / max(model_albedo(model), 1e-3), 0.75, 1.6))
