"""The simulated work cell, built with MuJoCo's ``MjSpec`` at run time (nothing is downloaded).

:class:`SimScene` owns one live ``mujoco.MjSpec``: the arm and its tool
(:mod:`urctl.backends.sim.arm`), the table, the floor, lights, cameras and whatever is added
later (cubes, paper sheets, obstacles, another tool). Every edit is made to that spec and
:meth:`SimScene.recompile` carries the simulation state over to the new model by name
(MuJoCo's ``mj_recompile``), so the arm, the cubes and the actuators keep their state.

World layout (metres, world frame = the table): the table top is the plane ``z = 0``;
the robot's ``base`` sits on it at ``T_world_base``; the floor is 0.75 m below.

The floor collides with objects only (the arm cannot reach it through the table). A
sheet of paper is an invisible collision box whose top is the sheet's corner plane, plus a
visible sheet 0.5 mm above it (so it does not flicker against the table top in pictures).

Geom names say what a geom is (contact classes, see :mod:`urctl.backends.sim.contacts`):
``robot/...`` arm links and tool bodies, ``robot/pad_left|right`` gripper finger pads,
``robot/pen_tip``, ``table``, ``floor``, ``cube/<name>``, ``paper/<name>`` (and the
visual-only ``paper_visual/<name>``), ``obstacle/<i>`` (static boxes, spheres and cylinders
of the planning scene, class ``obstacle``: fixed in the world, no joint).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from urctl.backends.base import Cube
from urctl.backends.sim._mj import mujoco
from urctl.backends.sim.arm import (
    ARM_JOINTS,
    SATURATION_ERROR_RAD,
    add_arm,
    effort_limits,
    mount_tool,
    pose_kwargs,
    remove_tool,
    uses_urdf_meshes,
)
from urctl.collision.scene import Box, Camera, Cylinder, Obstacle, Sphere, rpy_matrix
from urctl.errors import BackendError, InvalidInputError
from urctl.models import URModel
from urctl.se3 import quat_from_matrix
from urctl.tools import OBJECT_SOLIMP, OBJECT_SOLREF, PAD_SOLIMP, PAD_SOLREF, Tool

__all__ = [
    "ARM_JOINTS",
    "OBJECT_SOLIMP",
    "OBJECT_SOLREF",
    "PAD_SOLIMP",
    "PAD_SOLREF",
    "SATURATION_ERROR_RAD",
    "CubeSpec",
    "ObstacleSpec",
    "PaperSpec",
    "SimScene",
    "effort_limits",
    "obstacle_spec",
    "uses_urdf_meshes",
]

Array = NDArray[np.float64]

_TABLE_THICKNESS = 0.04
_TABLE_HEIGHT = 0.75
_PAPER_THICKNESS = 0.0002
_G = mujoco.mjtGeom

#: The pads' and the grasped objects' contact parameters are the gripper's
#: (:data:`urctl.tools.PAD_SOLREF` and beside it), where the grip's creep model reads them.


@dataclass(frozen=True)
class CubeSpec:
    """A free cube placed: its centre pose in world ``T_world_cube`` (4x4) and what it is."""

    T_world_cube: Array
    cube: Cube


@dataclass(frozen=True)
class PaperSpec:
    """A sheet fixed on the table: corner frame ``T_world_corner`` on its top surface,
    ``width_m`` along the corner's x, ``height_m`` along its y."""

    name: str
    T_world_corner: Array
    width_m: float
    height_m: float


@dataclass(frozen=True)
class ObstacleSpec:
    """A static obstacle in world: ``kind`` ``"box"``, ``"sphere"`` or ``"cylinder"``, its
    centre pose ``T_world_obstacle`` (4x4, m; a cylinder's axis is the local z) and
    ``size``: MuJoCo half sizes (box: three half edges; sphere: radius; cylinder: radius,
    half height), in metres."""

    kind: str
    T_world_obstacle: Array
    size: tuple[float, ...]


def obstacle_spec(obstacle: Obstacle, T_world_base: Array, i: int = 0) -> ObstacleSpec:
    """The scene geom of one planning obstacle (:mod:`urctl.collision.scene`) given in the
    robot's ``base`` frame: a ``Box`` (full edges ``size``), ``Sphere`` or ``Cylinder`` (full
    ``height`` along its local z), placed in world with ``T_world_base``; ``i`` numbers it
    in messages."""
    if not isinstance(obstacle, Box | Sphere | Cylinder):
        raise InvalidInputError(
            f"obstacle {i}: expected a urctl.collision Box, Sphere or Cylinder, "
            f"got {type(obstacle).__name__}"
        )
    T_base_ob = np.eye(4)
    T_base_ob[:3, 3] = obstacle.center
    size: tuple[float, ...]
    if isinstance(obstacle, Sphere):
        size = (obstacle.radius,)
    elif isinstance(obstacle, Box):
        T_base_ob[:3, :3] = rpy_matrix(obstacle.rpy)
        size = tuple(0.5 * e for e in obstacle.size)
    else:
        T_base_ob[:3, :3] = rpy_matrix(obstacle.rpy)
        size = (obstacle.radius, 0.5 * obstacle.height)
    return ObstacleSpec(obstacle.kind, np.asarray(T_world_base, dtype=float) @ T_base_ob, size)


def _translation(x: float, y: float, z: float) -> Array:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def _look_at(eye: Array, target: Array) -> list[float]:
    """Camera orientation (w, x, y, z) at ``eye`` looking at ``target`` with world z up
    (a MuJoCo camera looks along its -z, with y up in the image)."""
    fwd = target - eye
    fwd = fwd / np.linalg.norm(fwd)
    x = np.cross(fwd, [0.0, 0.0, 1.0])
    x = x / np.linalg.norm(x)
    y = np.cross(x, fwd)
    return list(quat_from_matrix(np.column_stack([x, y, -fwd])))


def _defaults(spec: Any) -> None:
    """Geom classes: ``robot`` (arm and tool), ``pad``, ``pen_tip`` and ``obstacle``."""
    robot = spec.add_default("robot", spec.default)
    robot.geom.material = "ur_link"
    robot.geom.friction = [0.6, 0.005, 0.0001]
    robot.geom.solref = [0.004, 1.0]
    pad = spec.add_default("pad", spec.default)
    pad.geom.material = "pad"
    pad.geom.friction = [1.2, 0.02, 0.002]
    pad.geom.condim = 4
    pad.geom.solref = list(PAD_SOLREF)
    pad.geom.solimp = list(PAD_SOLIMP)
    pad.geom.mass = 0.02
    obstacle = spec.add_default("obstacle", spec.default)
    obstacle.geom.material = "obstacle"
    obstacle.geom.friction = [0.6, 0.005, 0.0001]
    pen_tip = spec.add_default("pen_tip", spec.default)
    pen_tip.geom.material = "pen_tip"
    pen_tip.geom.friction = [0.2, 0.005, 0.0001]
    pen_tip.geom.condim = 3
    pen_tip.geom.solref = [0.01, 1.5]


def _assets(spec: Any) -> None:
    T = mujoco.mjtTexture
    B = mujoco.mjtBuiltin
    spec.add_texture(
        name="sky",
        type=T.mjTEXTURE_SKYBOX,
        builtin=B.mjBUILTIN_GRADIENT,
        rgb1=[0.92, 0.94, 0.97],
        rgb2=[0.55, 0.62, 0.72],
        width=512,
        height=512,
    )
    spec.add_texture(
        name="floor",
        type=T.mjTEXTURE_2D,
        builtin=B.mjBUILTIN_CHECKER,
        rgb1=[0.42, 0.44, 0.47],
        rgb2=[0.36, 0.38, 0.41],
        width=512,
        height=512,
        mark=mujoco.mjtMark.mjMARK_EDGE,
        markrgb=[0.5, 0.5, 0.52],
    )
    floor = spec.add_material(name="floor", texrepeat=[8.0, 8.0], reflectance=0.05)
    floor.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor"
    for name, rgba, specular, shininess in (
        ("table", (0.66, 0.58, 0.49, 1), 0.15, 0.2),
        ("leg", (0.3, 0.3, 0.32, 1), None, None),
        ("ur_link", (0.82, 0.84, 0.86, 1), 0.6, 0.6),
        ("ur_joint", (0.35, 0.6, 0.8, 1), 0.5, 0.5),
        ("gripper", (0.18, 0.18, 0.2, 1), 0.3, None),
        ("pad", (0.1, 0.1, 0.1, 1), None, None),
        ("pen", (0.15, 0.3, 0.75, 1), 0.5, None),
        ("pen_tip", (0.05, 0.05, 0.05, 1), None, None),
        ("paper", (0.98, 0.98, 0.96, 1), None, None),
        ("obstacle", (0.85, 0.55, 0.15, 0.6), None, None),
    ):
        mat = spec.add_material(name=name, rgba=list(rgba))
        if specular is not None:
            mat.specular = specular
        if shininess is not None:
            mat.shininess = shininess


def _options(spec: Any, model: URModel, physics_dt: float) -> None:
    spec.modelname = f"urctl_{model.name}"
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    spec.option.timestep = physics_dt
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    spec.memory = 20 * 1024 * 1024
    v = spec.visual
    v.global_.offwidth, v.global_.offheight = 1920, 1080
    v.global_.azimuth, v.global_.elevation = 150.0, -25.0
    v.quality.shadowsize, v.quality.offsamples = 2048, 0
    v.headlight.ambient = [0.35, 0.35, 0.35]
    v.headlight.diffuse = [0.35, 0.35, 0.35]
    v.headlight.specular = [0.1, 0.1, 0.1]
    v.map.znear, v.map.zfar, v.map.haze = 0.01, 50.0, 0.2
    v.rgba.haze = [0.9, 0.92, 0.95, 1.0]


def _world(spec: Any, model: URModel, T_world_base: Array) -> None:
    """Lights, floor, table (with legs) and, under a raised base, a pedestal."""
    tc = T_world_base[:3, 3]
    key, fill = np.array([1.2, -1.0, 2.8]), np.array([-1.5, 1.5, 2.0])  # light directions
    wb = spec.worldbody
    directional = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    wb.add_light(
        name="key",
        pos=list(tc + key),
        dir=list(-key),
        type=directional,
        castshadow=True,
        diffuse=[0.6, 0.6, 0.6],
        specular=[0.2, 0.2, 0.2],
    )
    wb.add_light(
        name="fill",
        pos=list(tc + fill),
        dir=list(-fill),
        type=directional,
        castshadow=False,
        diffuse=[0.25, 0.25, 0.27],
    )
    wb.add_geom(
        name="floor",
        type=_G.mjGEOM_PLANE,
        size=[0.0, 0.0, 0.05],
        pos=[0.0, 0.0, -_TABLE_HEIGHT],
        material="floor",
        contype=2,
        conaffinity=2,
    )
    half = max(0.7, model.reach + 0.15)
    table = wb.add_body(name="table", pos=[tc[0], tc[1], 0.0])
    table.add_geom(
        name="table",
        type=_G.mjGEOM_BOX,
        size=[half, half * 0.8, _TABLE_THICKNESS / 2],
        pos=[0.0, 0.0, -_TABLE_THICKNESS / 2],
        material="table",
    )
    leg_half = (_TABLE_HEIGHT - _TABLE_THICKNESS) / 2
    for sx in (-1, 1):
        for sy in (-1, 1):
            table.add_geom(
                type=_G.mjGEOM_BOX,
                contype=0,
                conaffinity=0,
                size=[0.03, 0.03, leg_half],
                pos=[
                    sx * (half - 0.06),
                    sy * (half * 0.8 - 0.06),
                    -(_TABLE_HEIGHT + _TABLE_THICKNESS) / 2,
                ],
                material="leg",
            )
    if T_world_base[2, 3] > 1e-3:  # a pedestal under a raised base
        h = T_world_base[2, 3]
        wb.add_geom(
            name="pedestal",
            type=_G.mjGEOM_CYLINDER,
            size=[0.1 * max(model.reach, 0.5), h / 2, 0.0],
            pos=[tc[0], tc[1], h / 2],
            material="leg",
        )


class SimScene:
    """The work cell as one editable ``mujoco.MjSpec`` (see the module docstring).

    Args:
        model: the arm; tool: mounted on ``tool0``; T_world_base: the robot's base in world
            (4x4, m); physics_dt: the physics step (s).
    """

    def __init__(self, model: URModel, tool: Tool, T_world_base: Array, physics_dt: float) -> None:
        from urctl.backends.sim.assets import ur5_urdf_spec

        self.model = model
        self.T_world_base = np.asarray(T_world_base, dtype=float)
        self.spec: Any = ur5_urdf_spec() if uses_urdf_meshes(model) else mujoco.MjSpec()
        self.tool = tool
        self.cubes: list[CubeSpec] = []
        #: the scene's named cameras added (:meth:`add_camera`)
        self.cameras: list[Camera] = []
        self.papers: list[PaperSpec] = []
        self.obstacles: list[ObstacleSpec] = []
        _options(self.spec, model, physics_dt)
        _defaults(self.spec)
        _assets(self.spec)
        _world(self.spec, model, self.T_world_base)
        add_arm(self.spec, model, self.T_world_base)
        mount_tool(self.spec, tool)
        wb = self.spec.worldbody
        wb.add_camera(name="overview", fovy=45.0)
        wb.add_camera(name="top", fovy=40.0)
        self._sync()

    # ---------------------------------------------------------------- edits
    def set_tool(self, tool: Tool) -> None:
        """Replace the mounted tool."""
        remove_tool(self.spec)
        mount_tool(self.spec, tool)
        self.tool = tool
        self._sync()

    def add_cube(self, c: CubeSpec) -> None:
        """A free cube (freejoint ``cube/<name>``, geom ``cube/<name>``)."""
        cube, h = c.cube, c.cube.size / 2
        body = self.spec.worldbody.add_body(name=f"cube/{cube.name}", **pose_kwargs(c.T_world_cube))
        body.add_freejoint(name=f"cube/{cube.name}")
        body.add_geom(
            name=f"cube/{cube.name}",
            type=_G.mjGEOM_BOX,
            size=[h, h, h],
            mass=cube.mass,
            rgba=[float(v) for v in cube.rgba],
            friction=[1.0, 0.01, 0.001],
            condim=4,
            solref=list(OBJECT_SOLREF),
            solimp=list(OBJECT_SOLIMP),
            contype=3,
            conaffinity=3,
        )
        self.cubes.append(c)
        self._sync()

    def add_paper(self, p: PaperSpec) -> None:
        """A sheet: a collision box below its corner plane and a visible sheet above it."""
        # thickness below and the visible sheet above the surface, whichever way the corner
        # frame's z points (a corner taught as a pen-down TCP pose has z into the table)
        up = 1.0 if p.T_world_corner[2, 2] >= 0.0 else -1.0
        T_c = p.T_world_corner @ _translation(
            p.width_m / 2, p.height_m / 2, -up * _PAPER_THICKNESS / 2
        )
        wb = self.spec.worldbody
        wb.add_geom(
            name=f"paper/{p.name}",
            type=_G.mjGEOM_BOX,
            size=[p.width_m / 2, p.height_m / 2, _PAPER_THICKNESS / 2],
            material="paper",
            friction=[0.3, 0.005, 0.0001],
            group=3,
            **pose_kwargs(T_c),
        )
        # what the camera sees: lifted 0.5 mm so it does not z-fight with the table top
        T_vis = p.T_world_corner @ _translation(p.width_m / 2, p.height_m / 2, up * 0.0005)
        wb.add_geom(
            name=f"paper_visual/{p.name}",
            type=_G.mjGEOM_BOX,
            size=[p.width_m / 2, p.height_m / 2, 0.0001],
            material="paper",
            contype=0,
            conaffinity=0,
            **pose_kwargs(T_vis),
        )
        self.papers.append(p)
        self._sync()

    def add_obstacle(self, ob: ObstacleSpec) -> None:
        """A static obstacle geom ``obstacle/<i>`` (class ``obstacle``), numbered from 0."""
        kinds = {"box": _G.mjGEOM_BOX, "sphere": _G.mjGEOM_SPHERE, "cylinder": _G.mjGEOM_CYLINDER}
        size = [*ob.size, 0.0, 0.0][:3]
        self.spec.worldbody.add_geom(
            self.spec.find_default("obstacle"),
            name=f"obstacle/{len(self.obstacles)}",
            type=kinds[ob.kind],
            size=size,
            **pose_kwargs(ob.T_world_obstacle),
        )
        self.obstacles.append(ob)
        self._sync()

    def _sync(self) -> None:
        """Contact excludes and cameras for what the scene now holds."""
        spec = self.spec
        for ex in list(spec.excludes):
            spec.delete(ex)
        # the shoulder turns about the vertical axis above the base and cannot reach the table;
        # excluding the pair saves a mesh-box test every step. The floor (contype 2) collides
        # with objects only (contype 3): the arm cannot reach it through the table.
        pairs = [("shoulder_link", "table")]
        if self.tool.kind == "gripper":
            pairs.append(("finger_left", "finger_right"))
        if self.tool.kind == "pen" and self.papers:
            # a sheet's surface and the table top coincide, and two stacked contacts make the
            # sprung pen chatter: the pen touches only the sheet; the backend checks the pen
            # tip against the table plane geometrically instead (pen.pen_into_table)
            pairs.append(("pen", "table"))
        if not uses_urdf_meshes(self.model):
            # the capsule arm's base cylinder holds joint 1's housing, which turns inside it
            pairs.append(("base", "shoulder_link"))
        else:
            # the pair the collision checker leaves out (urctl.collision.geometry.ALLOWED_PAIRS)
            # whose convex pieces do meet: the base's and the upper arm's in 4.5 % of uniform
            # random configurations, up to 24 mm, with the upper arm below the table (which the
            # table check refuses). Wrist 1 - wrist 3 (also left out) stay >= 13 mm apart.
            # Forearm - wrist 2 collide here as the checker checks them (PIECES_ONLY_PAIRS):
            # a fold of joint 4 that drives wrist 2 into the forearm shows as a contact.
            # Measured with mj_geomDistance on 1000 configurations in +-2 pi.
            pairs.append(("base_link", "upper_arm_link"))
        for a, b in pairs:
            spec.add_exclude(bodyname1=a, bodyname2=b)
        self._place_cameras()

    def _place_cameras(self) -> None:
        """An overview camera framing robot and work area, and a top camera over the work
        area (steeply down from the side facing the robot, under the wrist)."""
        Tb = self.T_world_base
        reach = self.model.reach
        # work area: in front of the robot (base -x, where q = 0 stretches the arm) and objects
        pts = [Tb[:3, 3] + Tb[:3, :3] @ np.array([-0.45 * reach, 0.0, 0.0])]
        pts += [c.T_world_cube[:3, 3] for c in self.cubes]
        pts += [
            (p.T_world_corner @ np.array([p.width_m / 2, p.height_m / 2, 0.0, 1.0]))[:3]
            for p in self.papers
        ]
        work = np.mean(pts, axis=0)
        target = 0.5 * (work + Tb[:3, 3])
        target[2] = 0.22 * reach
        fwd = Tb[:3, :3] @ np.array([-1.0, 0.0, 0.0])
        side = Tb[:3, :3] @ np.array([0.0, -1.0, 0.0])
        eye = target + 1.05 * reach * fwd + 0.95 * reach * side + np.array([0, 0, 0.7 * reach])
        top_target = work.copy()
        top_target[2] = 0.0
        top_eye = top_target + 0.45 * reach * fwd + np.array([0.0, 0.0, 0.85 * reach])
        for name, at, look in (("overview", eye, target), ("top", top_eye, top_target)):
            cam = self.spec.camera(name)
            cam.pos = list(at)
            cam.quat = _look_at(at, look)

    def add_camera(self, cam: Camera) -> None:
        """A fixed camera named ``cam.name`` at its eye, looking at its target (both in the
        robot's base frame)."""
        if cam.name in [c.name for c in self.cameras]:
            raise InvalidInputError(f"the simulation has a camera {cam.name!r} already")
        Tb = self.T_world_base
        eye = Tb[:3, :3] @ np.asarray(cam.eye) + Tb[:3, 3]
        target = Tb[:3, :3] @ np.asarray(cam.target) + Tb[:3, 3]
        self.spec.worldbody.add_camera(
            name=cam.name, fovy=float(cam.fovy), pos=list(eye), quat=_look_at(eye, target)
        )
        self.cameras.append(cam)

    # ---------------------------------------------------------------- compile
    def compile(self) -> Any:
        """A new ``mujoco.MjModel`` of the scene."""
        try:
            return self.spec.compile()
        except Exception as exc:
            raise BackendError(f"MuJoCo could not compile the scene: {exc}") from exc

    def recompile(self, m: Any, d: Any) -> tuple[Any, Any]:
        """The edited scene's model and data, with the state of ``d`` (model ``m``) carried
        over by name: joints, actuators, time."""
        try:
            return self.spec.recompile(m, d)
        except Exception as exc:
            raise BackendError(f"MuJoCo could not compile the scene: {exc}") from exc

    def to_xml(self) -> str:
        """The scene as MJCF text (for debugging or ``python -m mujoco.viewer``)."""
        return str(self.spec.to_xml())
