"""``SimRobot``: the MuJoCo simulation backend (the embedded default robot).

One :meth:`SimRobot.servo` call sets the joint position references, steps the physics
for one control period (``control_period / physics_dt`` substeps, default 2 x 1 ms at
500 Hz), then records the tracking log, contacts, the pen trace and, when recording,
a video frame (at video rate, not every step). Robot time is ``periods * control_period``
exactly. The same calls give the same trajectory (MuJoCo is deterministic on one thread).

Joint servo: see :mod:`urctl.backends.sim.arm` (PD position actuators with velocity
feed-forward, model-based gravity compensation, torques clipped at the effort limits).
The reference is held for the period, so while moving at ``v`` rad/s the measured joint
trails the last reference by about ``v * control_period`` (2 mrad at 1 rad/s, 500 Hz);
at rest it converges to the reference to ~1e-10 rad.

Grasp: **friction**, no weld or attachment. The gripper is a parallel jaw with two
slide-jointed fingers driven by force-limited position actuators (30 N per finger by
default, ``Tool.params["grip_force"]``; closing speed limited to ~0.1 m/s by damping, as a
real electric gripper) and rubber-like pads (friction 1.2, torsional friction, elliptic
friction cones with ``impratio=10``, stiff pad contacts). A 4 cm, 60 g cube is held by the
squeeze alone, so a poor grasp (off-centre, too little overlap, too fast) can really slip
or drop the cube. Measured in ``tests/test_sim_tools.py``: a 10 cm lift moves the cube
by 99.88 mm (0.12 mm of slip and arm sag), and the release puts it down where placed.

Pen: a spring-loaded pen (500 N/m, 15 mm travel, well damped) in a holder at ``tool0``;
the TCP is the pen tip at rest. Contacts between the tip and a sheet are recorded once
per control period as points in the sheet's corner frame (:meth:`SimRobot.pen_trace`).
A sheet's surface coincides with the table top, and two stacked contacts make a stiff
pen chatter, so with sheets in the scene the pen does not collide with the table; its tip
below the table plane outside every sheet is counted as a ``robot_table`` contact.

Contacts are classified once per control period (:mod:`urctl.backends.sim.contacts`;
:meth:`SimRobot.collisions`): ``robot_table``, ``robot_self``, ``robot_object`` and
``robot_obstacle``, each counted in control periods with such a contact; the pen trace and
its ink are :mod:`urctl.backends.sim.pen`, rendering :mod:`urctl.backends.sim.video`, the
tracking log :mod:`urctl.backends.sim.tracking`. ``SimRobot`` coordinates them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl import se3
from urctl.backends.base import (
    NO_TOOL,
    Cube,
    RobotEvent,
    Tool,
    Video,
    check_servo_target,
)
from urctl.backends.sim._mj import mujoco
from urctl.backends.sim.contacts import COLLISION_KINDS, ContactMonitor
from urctl.backends.sim.pen import PenRecorder, PenTrace
from urctl.backends.sim.scene import (
    ARM_JOINTS,
    CubeSpec,
    ObstacleSpec,
    PaperSpec,
    SimScene,
    obstacle_spec,
)
from urctl.backends.sim.servo import feed_forward_ctrl
from urctl.backends.sim.tracking import MAX_TRACKING_ROWS, TrackingBuffer, TrackingLog
from urctl.collision.scene import Obstacle, Scene
from urctl.errors import BackendError, InvalidInputError
from urctl.kinematics.fk import as_joints
from urctl.models import URModel
from urctl.models import model as get_model
from urctl.tools import gripper_geometry

__all__ = [
    "COLLISION_KINDS",
    "MAX_TRACKING_ROWS",
    "PenTrace",
    "SimRobot",
    "TrackingLog",
]

Array = NDArray[np.float64]

#: Default servo rate (Hz).
DEFAULT_RATE_HZ = 500.0
#: Default physics step (s); the control period is split into whole steps of at most this.
DEFAULT_PHYSICS_DT = 0.001
_GRIP_TIMEOUT_S = 0.6
_SETTLE_SPEED = 2e-3  # m/s: fingers count as settled below this
#: A release is done when each pad is this far (m) from the cube it held.
_RELEASE_CLEARANCE_M = 0.003
_STOP_TIMEOUT_S = 1.0
#: Two placements of the base count as the same within this (m, and rotation-matrix entries).
_SAME_POSE_TOL = 1e-9


def _as_pose(T: ArrayLike, name: str) -> Array:
    """One validated 4x4 pose (m), a copy (:func:`urctl.se3.validate_pose`)."""
    arr = np.array(se3.validate_pose(T, name))
    if arr.shape != (4, 4):
        raise InvalidInputError(f"{name} must be one 4x4 pose matrix, got shape {arr.shape}")
    return arr


class SimRobot:
    """A simulated UR arm on a table, streaming joint targets like ur_rtde's ``servoJ``.

    Args:
        model: the arm (:func:`urctl.model` or its name; default UR5); the nominal UR5 uses
            the published URDF and meshes, every other model a capsule arm from its DH table.
        tool: tool mounted on ``tool0`` (``NO_TOOL``, ``GRIPPER``, ``PEN`` or a custom
            :class:`~urctl.backends.base.Tool` with ``kind`` gripper/pen/none).
        T_world_base: pose of the robot's ``base`` in the world (4x4, m); the table top is
            the world plane ``z = 0``.
        control_rate_hz: servo rate (Hz); default 500 (the e-Series servo rate);
            pass ``model.control_rate_hz`` for the model's own (125 Hz on CB3 arms).
        physics_dt: largest physics step (s); the control period is split into
            ``ceil(period / physics_dt)`` equal steps (default 1 ms: 2 per 2 ms period).
        q0: initial joint angles (rad), default the model's home (:attr:`URModel.home`).
        obstacles: static obstacles in the robot's ``base`` frame: a
            :class:`~urctl.collision.Scene` or its boxes, spheres and cylinders (see
            :meth:`add_obstacles`).

    Frames: poses in and out are in the robot's ``base`` frame (``T_base_*``) unless the
    name says ``world``.
    """

    def __init__(
        self,
        model: URModel | str | None = None,
        tool: Tool = NO_TOOL,
        T_world_base: ArrayLike | None = None,
        control_rate_hz: float | None = None,
        physics_dt: float = DEFAULT_PHYSICS_DT,
        q0: ArrayLike | None = None,
        obstacles: Scene | Iterable[Obstacle] = (),
    ) -> None:
        if model is None or isinstance(model, str):
            model = get_model(model or "ur5")
        if not isinstance(model, URModel):
            raise InvalidInputError("model must be a URModel (urctl.model('ur5')) or a model name")
        if not isinstance(tool, Tool):
            raise InvalidInputError("tool must be a urctl Tool (NO_TOOL, GRIPPER, PEN, ...)")
        self.model: URModel = model
        if control_rate_hz is None:
            control_rate_hz = DEFAULT_RATE_HZ
        if not (isinstance(control_rate_hz, (int, float)) and 1.0 <= control_rate_hz <= 10000.0):
            raise InvalidInputError(
                f"control_rate_hz must be in [1, 10000] Hz, got {control_rate_hz}"
            )
        if not (isinstance(physics_dt, (int, float)) and 1e-5 <= physics_dt <= 0.01):
            raise InvalidInputError(f"physics_dt must be in [1e-5, 0.01] s, got {physics_dt}")
        #: Seconds per :meth:`servo` call.
        self.control_period: float = 1.0 / float(control_rate_hz)
        self.n_substeps: int = max(1, math.ceil(self.control_period / physics_dt - 1e-9))
        #: The physics step actually used (s): ``control_period / n_substeps``.
        self.physics_dt: float = self.control_period / self.n_substeps
        self.T_world_base: Array = (
            np.eye(4) if T_world_base is None else _as_pose(T_world_base, "T_world_base")
        )
        self._T_base_world = np.linalg.inv(self.T_world_base)
        self._tool = tool
        self._cubes: dict[str, CubeSpec] = {}
        self._papers: dict[str, PaperSpec] = {}
        self._scene = SimScene(self.model, tool, self.T_world_base, self.physics_dt)
        for ob in self._obstacle_specs(obstacles, 0):
            self._scene.add_obstacle(ob)
        self._k = 0  # control periods elapsed
        self._closed = False
        self._events: list[RobotEvent] = []
        self._tracking = TrackingBuffer()
        self._pen = PenRecorder(self.control_period, self._events)
        self._contact_state = False
        self._video: Any = None
        #: Called once per control period while the sim advances on its own (gripper dwell);
        #: the fault injector uses it so a fault due then fires on time.
        self.period_hook: Any = None
        self._m: Any = None  # mujoco.MjModel, set by _build
        self._d: Any = None  # mujoco.MjData
        self._q_ref: Array = np.zeros(6)
        self._gripper_closed = False
        self._build(first=True)
        q_init = self.model.home if q0 is None else q0
        self.reset(q_init)

    # ------------------------------------------------------------------ scene
    def scene_xml(self) -> str:
        """The MJCF text of the current scene (for debugging or ``python -m mujoco.viewer``)."""
        return self._scene.to_xml()

    def _build(self, first: bool = False, new_tool: bool = False) -> None:
        """(Re)compile the scene; a rebuild carries the state over (:meth:`SimScene.recompile`)."""
        if first:
            m = self._scene.compile()
            d = mujoco.MjData(m)
        else:
            m, d = self._scene.recompile(self._m, self._d)
        self._m, self._d = m, d
        self._qadr = np.array([m.joint(j).qposadr[0] for j in ARM_JOINTS])
        self._dadr = np.array([m.joint(j).dofadr[0] for j in ARM_JOINTS])
        self._act = np.array([m.actuator(j).id for j in ARM_JOINTS])
        kp = m.actuator_gainprm[self._act, 0]
        kv = -m.actuator_biasprm[self._act, 2]
        self._kv_over_kp = kv / kp
        self._kp = kp
        self._fingers: list[int] = []
        self._finger_dof: list[int] = []
        if self._tool.kind == "gripper":
            self._fingers = [m.actuator(f"finger_{s}").id for s in ("left", "right")]
            self._finger_dof = [m.joint(f"finger_{s}").dofadr[0] for s in ("left", "right")]
            self._finger_qadr = [m.joint(f"finger_{s}").qposadr[0] for s in ("left", "right")]
            grip = gripper_geometry(self._tool)
            target = 0.0 if self._gripper_closed else grip["max_opening"] / 2
            if first or new_tool:
                d.ctrl[self._fingers] = target
                d.qpos[self._finger_qadr] = target
        if first:
            self._contacts = ContactMonitor(self._events, m, self._papers)
        else:
            self._contacts.rebind(m, self._papers)
        self._site_base = m.site("base").id
        self._site_tool0 = m.site("tool0").id
        self._site_tcp = m.site("tcp").id
        mujoco.mj_forward(m, d)
        if self._video is not None:
            self._video.rebind(m)

    def _check_open(self) -> None:
        if self._closed:
            raise BackendError("this SimRobot is closed; create a new one")

    # ------------------------------------------------------------------ protocol
    @property
    def name(self) -> str:
        """``"sim"``."""
        return "sim"

    @property
    def time(self) -> float:
        """Robot time (s): whole control periods since construction."""
        return self._k * self.control_period

    @property
    def tool(self) -> Tool:
        """The mounted tool."""
        return self._tool

    def q(self) -> Array:
        """Measured joint positions (rad), ``(6,)``."""
        return self._d.qpos[self._qadr].copy()

    def qd(self) -> Array:
        """Measured joint velocities (rad/s), ``(6,)``."""
        return self._d.qvel[self._dadr].copy()

    def effort(self) -> Array:
        """Current joint torques from the actuators incl. gravity compensation (N m), ``(6,)``."""
        return self._d.qfrc_actuator[self._dadr].copy()

    def servo(self, q_target: ArrayLike) -> None:
        """Stream one joint reference (rad, ``(6,)``) and advance one control period.

        The reference is held for the period (zero-order hold) with a velocity feed-forward
        ``(q_target - previous q_target) / control_period``.
        """
        if self._closed:
            raise BackendError("this SimRobot is closed; create a new one")
        q_t = check_servo_target(self.model, q_target)
        qd_ff = (q_t - self._q_ref) / self.control_period
        self._q_ref = q_t
        self._advance(q_t, qd_ff)

    def servo_ff(self, q_target: ArrayLike, qd: ArrayLike, qdd: ArrayLike | None = None) -> None:
        """:meth:`servo` with the trajectory's own velocity ``qd`` (rad/s) and acceleration
        ``qdd`` (rad/s^2, optional) at the period's end as feed-forward
        (:mod:`urctl.backends.sim.servo`)."""
        if self._closed:
            raise BackendError("this SimRobot is closed; create a new one")
        q_t = check_servo_target(self.model, q_target)
        self._q_ref = q_t
        args = (self._dadr, self._kp, self._kv_over_kp, self.control_period)
        self._advance(q_t, None, feed_forward_ctrl(self._m, self._d, args, q_t, qd, qdd))

    def _advance(self, q_ref: Array, qd_ff: Array | None, ctrl: Array | None = None) -> None:
        m, d = self._m, self._d
        d.ctrl[self._act] = q_ref + self._kv_over_kp * qd_ff if ctrl is None else ctrl
        mujoco.mj_step(m, d, self.n_substeps)
        self._k += 1
        q = d.qpos[self._qadr]
        if not math.isfinite(q.sum()):
            raise BackendError(
                "the simulation diverged (non-finite state); lower physics_dt or the command rate"
            )
        t = self._k * self.control_period
        self._tracking.append(t, q_ref, q, d.qvel[self._dadr], d.qfrc_actuator[self._dadr])
        if self._contact_state or self._contacts.needs_scan(d):
            self._pen.record(t, self._contacts.scan(m, d, t))
            self._contact_state = self._pen.down or self._contacts.touching
        if self._video is not None and t + 1e-12 >= self._video.next_time:
            self._video.capture(d, t, self._ink_segments())

    def stop(self) -> None:
        """Hold the current position: step until the arm is still (at most 1 s of robot time).

        Advances robot time by whole control periods; safe to call twice.
        """
        self._check_open()
        q_hold = self.q()
        self._q_ref = q_hold
        n_max = round(_STOP_TIMEOUT_S / self.control_period)
        for _ in range(n_max):
            if np.abs(self.qd()).max() < 1e-3:
                break
            self._advance(q_hold, np.zeros(6))
        self._events.append(RobotEvent(self.time, "stop", {"q": q_hold.tolist()}))

    def set_tool(self, tool: Tool) -> None:
        """Mount ``tool`` on ``tool0``: rebuilds the scene, keeping the arm's and objects' state."""
        self._check_open()
        if not isinstance(tool, Tool):
            raise InvalidInputError("set_tool needs a urctl Tool (e.g. GRIPPER, PEN, NO_TOOL)")
        self._tool = tool
        self._gripper_closed = False
        self._scene.set_tool(tool)
        self._build(new_tool=True)
        self._events.append(RobotEvent(self.time, "tool", {"name": tool.name, "kind": tool.kind}))

    def set_gripper(self, closed: bool, wait: bool = True) -> None:
        """Close (grip) or open (release) the gripper and wait until the fingers settle.

        The arm holds its last reference meanwhile; robot time advances by the closing time
        (0.1-0.3 s, at most 0.6 s); releasing a held cube returns once both pads are 3 mm
        clear of it (~0.03 s; the fingers go on opening). Records a ``grip`` event
        (``data["object"]``: the cube between both pads, or ``None``) or a ``release`` event.
        A no-op without a gripper. ``wait=False``: return at once (fingers move with the servo)."""
        self._check_open()
        if self._tool.kind != "gripper":
            return
        g = gripper_geometry(self._tool)
        self._gripper_closed = bool(closed)
        releasing = not closed and self.grasped() is not None
        w_release = (self.gripper_width() or 0.0) + 2.0 * _RELEASE_CLEARANCE_M
        self._d.ctrl[self._fingers] = 0.0 if closed else g["max_opening"] / 2
        n_max = round(_GRIP_TIMEOUT_S / self.control_period) if wait else 0
        n_min = round(0.05 / self.control_period)
        for i in range(n_max):
            self._advance(self._q_ref, np.zeros(6))
            if self.period_hook is not None:
                self.period_hook()  # may raise (an injected fault during the dwell)
            if releasing and self.grasped() is None and (self.gripper_width() or 0.0) >= w_release:
                break
            if i >= n_min and np.abs(self._d.qvel[self._finger_dof]).max() < _SETTLE_SPEED:
                break
        held = self.grasped()
        kind = "grip" if closed else "release"
        self._events.append(
            RobotEvent(self.time, kind, {"object": held, "width_m": self.gripper_width()})
        )

    def events(self) -> list[RobotEvent]:
        """Events so far (grip, release, pen_down, pen_up, collision, stop, ...), oldest first."""
        return list(self._events)

    def close(self) -> None:
        """Finish any video and release MuJoCo's memory; the robot is unusable afterwards."""
        if self._closed:
            return
        self.stop_video()
        self._closed = True

    def __enter__(self) -> SimRobot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ sim-specific
    def reset(self, q: ArrayLike) -> None:
        """Teleport the arm to ``q`` (rad) with zero velocity and hold it there.

        Robot time, logs and objects are kept; nothing is integrated.
        """
        self._check_open()
        qa = as_joints(q, "q")
        if qa.shape != (6,):
            raise InvalidInputError(f"q must have shape (6,), got {qa.shape}")
        d = self._d
        d.qpos[self._qadr] = qa
        d.qvel[self._dadr] = 0.0
        d.ctrl[self._act] = qa
        d.qacc_warmstart[:] = 0.0
        self._q_ref = qa.copy()
        mujoco.mj_forward(self._m, d)

    def tool0_pose(self) -> Array:
        """``T_base_tool0`` (4x4, m) of the simulated flange, read from the MuJoCo body."""
        return self._T_base_world @ self._site_pose(self._site_tool0)

    def tcp_pose(self) -> Array:
        """``T_base_tcp`` (4x4, m) of the simulated tool centre point."""
        return self._T_base_world @ self._site_pose(self._site_tcp)

    def _site_pose(self, site: int) -> Array:
        T = np.eye(4)
        T[:3, :3] = self._d.site_xmat[site].reshape(3, 3)
        T[:3, 3] = self._d.site_xpos[site]
        return T

    def add_cube(self, T_base_cube: ArrayLike, cube: Cube | None = None) -> None:
        """Add a free ``cube`` (default :class:`~urctl.backends.base.Cube`) with its centre at
        ``T_base_cube`` (4x4, m, base frame).

        Its edge ``size`` is 1-20 cm, its ``mass`` 0.001-10 kg. To rest on the table its
        centre must be ``size / 2`` above the world plane ``z = 0``. Rebuilds the scene.
        """
        self._check_open()
        T = _as_pose(T_base_cube, "T_base_cube")
        c = cube or Cube()
        size, mass, name, rgba = c.size, c.mass, c.name, c.rgba
        if not (0.01 <= size <= 0.2) or not (0.001 <= mass <= 10.0):
            raise InvalidInputError(
                f"cube size must be 0.01-0.2 m and mass 0.001-10 kg; got {size}, {mass}"
            )
        if name in self._cubes or "/" in name:
            raise InvalidInputError(f"cube name {name!r} is taken or contains '/'")
        if len(rgba) != 4 or not all(0.0 <= float(c) <= 1.0 for c in rgba):
            raise InvalidInputError(f"rgba must be 4 numbers in [0, 1], got {rgba!r}")
        T_world = self.T_world_base @ T
        if T_world[2, 3] - size / 2 < -1e-3:
            raise InvalidInputError(
                f"the cube would be {-(T_world[2, 3] - size / 2) * 1000:.1f} mm inside the table; "
                f"put its centre at least size/2 = {size / 2} m above world z = 0"
            )
        self._cubes[name] = CubeSpec(T_world, c)
        self._scene.add_cube(self._cubes[name])
        self._build()

    def add_obstacles(self, obstacles: Scene | Iterable[Obstacle]) -> None:
        """Add static obstacles given in the robot's ``base`` frame; rebuilds the scene.

        ``obstacles`` is a :class:`~urctl.collision.Scene` (its ``T_world_base`` must be
        this robot's) or its :class:`~urctl.collision.Box`, ``Sphere`` and ``Cylinder``
        obstacles (metres, radians; rpy as in URDF, ``R = Rz(yaw) Ry(pitch) Rx(roll)``).
        They become fixed geoms named ``obstacle/<i>`` (numbered from 0 in the order
        added); arm or tool contacts with them are counted as ``robot_obstacle`` in
        :meth:`collisions`. A scene's named cameras (:class:`~urctl.collision.Camera`) join
        the simulation's, for :meth:`start_video` and :meth:`render` by name.
        """
        self._check_open()
        new = self._obstacle_specs(obstacles, len(self._scene.obstacles))
        for ob in new:
            self._scene.add_obstacle(ob)
        cams = obstacles.cameras if isinstance(obstacles, Scene) else ()
        for cam in cams:
            self._scene.add_camera(cam)
        if new or cams:
            self._build()

    def _obstacle_specs(
        self, obstacles: Scene | Iterable[Obstacle], first: int
    ) -> list[ObstacleSpec]:
        if isinstance(obstacles, Scene):
            if np.abs(obstacles.T_world_base - self.T_world_base).max() > _SAME_POSE_TOL:
                raise InvalidInputError(
                    "the obstacle scene's T_world_base is not this simulation's; build both "
                    "with the same robot placement"
                )
            obstacles = obstacles.obstacles
        return [obstacle_spec(ob, self.T_world_base, first + i) for i, ob in enumerate(obstacles)]

    def object_pose(self, name: str = "cube") -> Array:
        """``T_base_<name>``: the pose of a cube's centre in base (4x4, m)."""
        if name not in self._cubes:
            raise InvalidInputError(f"no object {name!r}; objects: {sorted(self._cubes)}")
        b = self._m.body(f"cube/{name}").id
        T = np.eye(4)
        T[:3, :3] = self._d.xmat[b].reshape(3, 3)
        T[:3, 3] = self._d.xpos[b]
        return self._T_base_world @ T

    def add_paper(
        self, T_base_corner: ArrayLike, width_m: float, height_m: float, name: str = "paper"
    ) -> None:
        """Fix a paper sheet whose corner frame is ``T_base_corner`` (4x4, m, base frame).

        The sheet's top surface is the corner frame's xy-plane; it covers ``x`` in
        ``[0, width_m]`` and ``y`` in ``[0, height_m]``. A sheet lying on the table has its
        corner at world ``z = 0`` and z up. Rebuilds the scene.
        """
        self._check_open()
        T = _as_pose(T_base_corner, "T_base_corner")
        if not (0.01 <= width_m <= 2.0 and 0.01 <= height_m <= 2.0):
            raise InvalidInputError("paper width_m and height_m must be 0.01-2 m")
        if name in self._papers or "/" in name:
            raise InvalidInputError(f"paper name {name!r} is taken or contains '/'")
        self._papers[name] = PaperSpec(name, self.T_world_base @ T, float(width_m), float(height_m))
        self._scene.add_paper(self._papers[name])
        self._build()

    def pen_trace(self) -> PenTrace:
        """All pen-tip contacts with paper so far, in each sheet's corner frame."""
        return self._pen.trace()

    def collisions(self) -> dict[str, int]:
        """Counts of control periods with contact: ``robot_table``, ``robot_self``,
        ``robot_object``, ``robot_obstacle`` (see :mod:`urctl.backends.sim.contacts`), and
        their ``total``."""
        return self._contacts.counts()

    def collision_pairs(self) -> dict[str, list[tuple[str, str]]]:
        """The geom pairs seen in each collision class (names as in the scene)."""
        return self._contacts.pairs()

    def tracking_log(self) -> TrackingLog:
        """Commanded vs measured joints and effort, one row per control period (the most
        recent :data:`MAX_TRACKING_ROWS` periods at most, about 4 minutes at 500 Hz)."""
        return self._tracking.log()

    def gripper_width(self) -> float | None:
        """Distance between the finger pads (m), ``None`` without a gripper."""
        if self._tool.kind != "gripper":
            return None
        return float(self._d.qpos[self._finger_qadr].sum())

    def grasped(self) -> str | None:
        """Name of the cube touching both finger pads, or ``None``."""
        if self._tool.kind != "gripper":
            return None
        return self._contacts.grasped(self._d)

    def _ink_segments(self) -> list[tuple[Array, Array]]:
        """World-frame ink segments of the pen trace, for pictures (see the pen module)."""
        return self._pen.ink_segments(self._papers)

    # ------------------------------------------------------------------ video
    def start_video(self, path: str | Path, video: Video | None = None) -> None:
        """Record an MP4 (H.264) as ``video`` says (default :class:`~urctl.backends.base.Video`:
        30 fps, 640 x 480, the ``"overview"`` camera; or ``"top"``, or a ``Framing``).

        Frames are rendered offscreen (``MUJOCO_GL=egl``) every ``1 / fps`` s of robot time,
        starting now; :meth:`stop_video` (or :meth:`close`) finishes the file.
        """
        self._check_open()
        from urctl.backends.sim.video import VideoRecorder

        if self._video is not None:
            raise BackendError("a video is already recording; call stop_video() first")
        self._video = VideoRecorder(self._m, Path(path), video or Video(), self._scene)
        self._video.capture(self._d, self.time, self._ink_segments())

    def stop_video(self) -> Path | None:
        """Finish the video being recorded; returns its path (``None`` if none)."""
        if self._video is None:
            return None
        path = self._video.close()
        self._video = None
        return path

    def render(
        self, width: int = 640, height: int = 480, camera: str = "overview"
    ) -> NDArray[np.uint8]:
        """One RGB frame of the current state, ``(height, width, 3)`` uint8."""
        self._check_open()
        from urctl.backends.sim.video import render_frame

        return render_frame(self._m, self._d, width, height, camera, self._ink_segments())

    def render_png(
        self, path: str | Path, width: int = 640, height: int = 480, camera: str = "overview"
    ) -> Path:
        """Save the current state as a PNG picture; returns the path."""
        from urctl.backends.sim.video import write_png

        return write_png(Path(path), self.render(width, height, camera))

    # ------------------------------------------------------------------ misc
    @property
    def mj_model(self) -> Any:
        """The compiled ``mujoco.MjModel`` (changes when the scene is rebuilt)."""
        return self._m

    @property
    def mj_data(self) -> Any:
        """The live ``mujoco.MjData``."""
        return self._d

    def __repr__(self) -> str:
        return (
            f"SimRobot({self.model.name!r}, tool={self._tool.name!r}, t={self.time:.3f} s, "
            f"{1 / self.control_period:g} Hz x {self.n_substeps} substeps)"
        )


def with_tool(tool: Tool, **params: Any) -> Tool:
    """``tool`` with some ``params`` changed (e.g. ``with_tool(GRIPPER, grip_force=40.0)``)."""
    return replace(tool, params={**tool.params, **params})
