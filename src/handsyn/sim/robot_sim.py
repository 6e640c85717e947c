"""A robot hand in MuJoCo: position actuators follow the commands; off-screen rendering to RGB arrays."""
from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

from handsyn.mujoco_gl import configure_gl

configure_gl()
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from handsyn.errors import HandsynError, InputError  # noqa: E402
from handsyn.robots.kinematics import RobotKinematics  # noqa: E402
from handsyn.robots.spec import RobotSpec, load_robot  # noqa: E402
from handsyn.sim.physics import SelfContacts, load_sim_model  # noqa: E402
from handsyn.sim.camera import PalmCamera, add_studio, camera_landmarks, exposure_for  # noqa: E402

if TYPE_CHECKING:
    from handsyn.capture.observation import HandObservation

__all__ = ["RobotSim", "SimBackend"]


class RobotSim:
    """Simulate a robot: set command targets, advance time, read joint positions, render.

    Parameters
    ----------
    spec : RobotSpec or str
        The robot (or its name).
    mjcf : path, optional
        Explicit MJCF (``--mjcf``).

    The model is the MJCF with the robot's ``sim:`` block applied (:func:`handsyn.sim.physics.load_sim_model`).
    """

    def __init__(self, spec: RobotSpec | str, mjcf: str | os.PathLike[str] | None = None) -> None:
        self.spec = load_robot(spec) if isinstance(spec, str) else spec
        self.model = load_sim_model(self.spec, mjcf)
        self.data = mujoco.MjData(self.model)
        self.kin = RobotKinematics(self.spec, model=self.model)
        self.actuators = self.kin.actuator_ids
        self._contacts = SelfContacts(self.model, self.actuators)
        self.reset()
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        self._camera: Any = None
        self._exposure = 1.0
        self._free = mujoco.MjvCamera()   # the scene is built with it, then PalmCamera moves the GL camera
        mujoco.mjv_defaultFreeCamera(self.model, self._free)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def reset(self, posture: np.ndarray | None = None) -> None:
        """Put the robot at ``posture`` (default: safe), at rest, with matching targets."""
        q = self.spec.safe if posture is None else np.asarray(posture, dtype=float)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self.kin.qpos(q)
        self.data.ctrl[self.actuators] = q
        mujoco.mj_forward(self.model, self.data)

    def set_target(self, cmd: np.ndarray) -> None:
        """Position-actuator targets (n_joints,) rad; values are clipped to the actuators' control range."""
        cmd = np.asarray(cmd, dtype=float)
        if cmd.shape != (self.spec.n_joints,):
            raise InputError(f"robot {self.spec.name!r} takes {self.spec.n_joints} targets, got {cmd.shape}")
        self.data.ctrl[self.actuators] = cmd

    @property
    def target(self) -> np.ndarray:
        return self.data.ctrl[self.actuators].copy()

    def step(self, seconds: float) -> None:
        """Advance the physics by ``seconds`` (rounded to whole time steps, at least one)."""
        n = max(int(round(seconds / self.model.opt.timestep)), 1)
        mujoco.mj_step(self.model, self.data, nstep=n)

    def positions(self) -> np.ndarray:
        """Joint positions in command space (n_joints,) rad (tendon actuators read their tendon length)."""
        return self.kin.command_from_qpos(self.data.qpos)

    def self_contacts(self) -> np.ndarray:
        """(n_joints,) bool: the command joints that press a body they move on another part of the robot."""
        return self._contacts.touching(self.data)

    # ---- rendering -------------------------------------------------------------------------------------------
    def _make_camera(self) -> Any:
        """The render camera: the YAML's ``view`` (a fixed free camera) when given, else a :class:`PalmCamera` for a
        hand (a YAML ``mimicry.palm`` block), else the MJCF's ``front`` camera or a default free one."""
        view = self.spec.view
        if not view and (self.spec.mimicry or {}).get("palm"):
            rest = mujoco.MjData(self.model)          # framed at the open (safe) posture, whatever the state now
            rest.qpos[:] = self.kin.qpos(self.spec.safe)
            mujoco.mj_kinematics(self.model, rest)
            self._exposure = exposure_for(self.model)
            return PalmCamera(self.spec, self.model, rest)
        if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, "front") >= 0 and not view:
            return "front"
        cam = mujoco.MjvCamera()
        mujoco.mjv_defaultFreeCamera(self.model, cam)
        cam.lookat[:] = view.get("lookat", self.model.stat.center)
        cam.distance = float(view.get("distance", 1.6 * self.model.stat.extent))
        cam.azimuth = float(view.get("azimuth", 180.0))
        cam.elevation = float(view.get("elevation", -30.0))
        return cam

    @property
    def camera(self) -> Any:
        """The render camera: a :class:`~handsyn.sim.camera.PalmCamera` (a hand without a ``view``), else a MuJoCo
        camera (an ``MjvCamera`` or a camera name)."""
        if self._camera is None:
            self._camera = self._make_camera()
        return self._camera

    def render(self, width: int = 480, height: int = 480, hand: np.ndarray | HandObservation | None = None,
               handedness: str | None = None, dt: float | None = None) -> np.ndarray:
        """Render the current state off-screen; returns (height, width, 3) uint8 RGB.

        A hand (a robot with a ``mimicry.palm`` block) is shown as the person's camera shows the person's hand:
        ``hand`` is a detected hand (its image landmarks are used, :func:`~handsyn.sim.camera.camera_landmarks`) or
        landmarks (21, 3) in camera-aligned axes (:func:`~handsyn.sim.camera.person_palm_axes`), ``handedness``
        its side (taken from a detected hand), ``dt`` s the
        time since the previous frame. A video passes ``dt`` every frame, with ``hand=None`` when no hand is seen
        (the camera holds, then turns back to the default view); without ``hand`` and ``dt`` the camera stays
        where it is (at first: palm to the viewer, fingers up). A robot with a YAML ``view`` (the arms), or without
        a ``mimicry.palm`` block, is shown by that fixed camera and ``hand`` is not used.

        Raises
        ------
        HandsynError
            When no OpenGL backend works (set ``MUJOCO_GL=egl`` or install OSMesa).
        """
        key = (int(width), int(height))
        r = self._renderers.get(key)
        if r is None:
            vis = self.model.vis.global_
            vis.offwidth, vis.offheight = max(vis.offwidth, key[0]), max(vis.offheight, key[1])
            if self.model.nlight == 0:  # bare hand models (menagerie right_hand.xml) bring no light
                self.model.vis.headlight.ambient[:] = 0.5
                self.model.vis.headlight.diffuse[:] = 0.7
            try:
                r = mujoco.Renderer(self.model, height=key[1], width=key[0])
            except Exception as exc:  # the GL backends raise assorted error types
                hint = "" if os.environ.get("MUJOCO_GL") else (
                    " (MUJOCO_GL was unset when mujoco was first imported, so MuJoCo tried a windowed GL)")
                raise HandsynError(
                    f"MuJoCo off-screen rendering failed{hint}: {type(exc).__name__}: {exc}; set MUJOCO_GL=egl, or "
                    "MUJOCO_GL=osmesa after 'apt-get install libosmesa6', before starting Python") from None
            self._renderers[key] = r
        cam = self.camera
        if isinstance(cam, PalmCamera):
            if hasattr(hand, "landmarks"):   # a HandObservation
                hand, handedness = camera_landmarks(hand), hand.handedness
            if hand is not None or dt is not None:
                cam.update(hand, handedness, 1 / 30 if dt is None else dt)
            r.update_scene(self.data, camera=self._free)
            cam.apply(r.scene, self.data)
            add_studio(r.scene, behind=cam.distance + 2.5 * cam.radius, exposure=self._exposure)
        else:
            r.update_scene(self.data, camera=cam)
        # shadows and reflections cost most of a software-GL frame and add little to a hand picture
        r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        return r.render().copy()

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    def __enter__(self) -> RobotSim:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class SimBackend:
    """A :class:`handsyn.link.RobotBackend` that drives a :class:`RobotSim` in (scaled) real time.

    Parameters
    ----------
    sim : RobotSim
    realtime : float
        Simulated seconds per wall second.
    """

    def __init__(self, sim: RobotSim, realtime: float = 1.0) -> None:
        self.sim = sim
        self.spec = sim.spec
        self.realtime = float(realtime)
        self._last: float | None = None
        self.tasks: list[str] = []

    def apply(self, positions: np.ndarray, t: float) -> None:
        self.sim.set_target(positions)

    def task(self, name: str, score: float | None) -> None:
        self.tasks.append(name)
        if name in ("home", "open"):
            self.sim.set_target(self.spec.neutral if name == "home" else self.spec.safe)
        elif name == "stop":
            self.sim.set_target(self.sim.positions().clip(self.spec.lower, self.spec.upper))

    def measured(self) -> np.ndarray:
        return self.sim.positions()

    def step(self, t: float) -> None:
        if self._last is not None:
            dt = min(t - self._last, 0.1) * self.realtime
            if dt > 0:
                self.sim.step(dt)
        self._last = t
