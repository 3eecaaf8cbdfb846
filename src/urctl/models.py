"""Immutable model data for the Universal Robots family.

DH parameters are Universal Robots' published table "DH parameters for calculations of
kinematics and dynamics" (standard DH: ``T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``),
which takes the controller's ``base`` frame to DH frame 6, which has ``tool0``'s pose.
Speed limits are the joint maximum speeds in each robot's user manual.

>>> import urctl
>>> m = urctl.model("ur5")
>>> float(m.d[0]), float(m.a[1])
(0.089159, -0.425)
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl.errors import InvalidInputError, UnknownModelError

__all__ = [
    "DEFAULT_HOME",
    "DEGREE_LIKE",
    "JOINT_NAMES",
    "LINK_NAMES",
    "MODEL_NAMES",
    "URModel",
    "check_joint_values",
    "from_dh",
    "looks_like_degrees",
    "model",
    "using_model",
]

#: Joint names in urctl's joint order, as UR's URDFs name them.
JOINT_NAMES = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
#: The moving link after each joint, as UR's URDFs name them.
LINK_NAMES = (
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
)

_TWO_PI = 2.0 * math.pi
_ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)
_DEG = math.pi / 180.0
#: Angles this large (rad, in absolute value) that break the radian limits are taken for
#: degrees given as radians.
DEGREE_LIKE = 360.0 + 1e-9


#: The home configuration of every UR model (rad): upper arm up, forearm forward, flange
#: pointing down (shoulder_lift -90 deg, elbow +90 deg, wrist_1 -90 deg, wrist_2 -90 deg).
#: Clear of the table and of every singularity, so any scheme can leave it. Read-only.
DEFAULT_HOME = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])
DEFAULT_HOME.setflags(write=False)


def _readonly(x: ArrayLike, shape: tuple[int, ...], name: str) -> NDArray[np.float64]:
    arr = np.array(x, dtype=np.float64)
    if arr.shape != shape:
        raise InvalidInputError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} must be finite, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class URModel:
    """One UR arm's kinematic data (SI units: metres, radians, seconds). Immutable.

    Attributes:
        name: model name, e.g. ``"ur5"``.
        d, a, alpha: standard DH parameters, shape ``(6,)``, from ``base`` to DH frame 6 (= ``tool0``).
        q_offset: joint-angle offsets added before the DH product (zero for UR's table; a
            calibrated robot may carry ``delta_theta`` values here).
        q_min, q_max: joint position limits (rad), shape ``(6,)``.
        qd_max: joint speed limits (rad/s), shape ``(6,)``.
        qdd_max: joint acceleration limits used for planning (rad/s^2), shape ``(6,)``.
        control_rate_hz: the controller's servo rate (125 Hz CB3, 500 Hz e-Series).
        series: ``"cb3"`` or ``"e"``.
        mesh_source: where meshes come from (``"example-robot-data"`` or ``None`` for capsules).
        home: the home configuration (rad), shape ``(6,)``, read-only: where the CLI, the
            backends and the viewer start when no joint angles are given
            (:data:`DEFAULT_HOME` unless set). Not checked against the limits (a model with
            narrowed limits may keep it).
        payload_kg: the rated payload (kg) from Universal Robots' data sheets (None when
            unknown).
        rated_reach_m: the reach Universal Robots publishes for the arm (m, its data sheet;
            None when unknown). Not a kinematic quantity: :attr:`reach` is the one computed
            from the DH table.
    """

    name: str
    d: NDArray[np.float64]
    a: NDArray[np.float64]
    alpha: NDArray[np.float64]
    q_offset: NDArray[np.float64]
    q_min: NDArray[np.float64]
    q_max: NDArray[np.float64]
    qd_max: NDArray[np.float64]
    qdd_max: NDArray[np.float64]
    control_rate_hz: float = 500.0
    series: str = "e"
    mesh_source: str | None = None
    calibrated: bool = field(default=False)
    home: NDArray[np.float64] = field(default_factory=lambda: DEFAULT_HOME)
    payload_kg: float | None = None
    rated_reach_m: float | None = None
    _nominal: bool = field(default=False, init=False, repr=False)

    def __post_init__(self) -> None:
        for attr in ("d", "a", "alpha", "q_offset", "q_min", "q_max", "qd_max", "qdd_max", "home"):
            object.__setattr__(self, attr, _readonly(getattr(self, attr), (6,), attr))
        if np.any(self.q_min >= self.q_max):
            raise InvalidInputError("q_min must be below q_max on every joint")
        if np.any(self.qd_max <= 0) or np.any(self.qdd_max <= 0):
            raise InvalidInputError("qd_max and qdd_max must be positive")
        if not (self.control_rate_hz > 0):
            raise InvalidInputError("control_rate_hz must be positive")
        object.__setattr__(self, "_nominal", self._compute_nominal())

    @property
    def control_period(self) -> float:
        """Controller servo period in seconds."""
        return 1.0 / self.control_rate_hz

    @property
    def reach(self) -> float:
        """``tool0``'s distance from the shoulder axis with the arm stretched out (m):
        ``|a2| + |a3| + d5 + d6``, from the DH table (a bound used to scale scenes and refuse
        unreachable goals; UR's published figure is :attr:`rated_reach_m`)."""
        return float(abs(self.a[1]) + abs(self.a[2]) + abs(self.d[4]) + abs(self.d[5]))

    @property
    def is_nominal_ur_geometry(self) -> bool:
        """True when the DH table has UR's structure and no joint offsets (closed-form IK is exact)."""
        return self._nominal

    def _compute_nominal(self) -> bool:
        return bool(
            not np.any(self.q_offset)
            and np.allclose(self.alpha, _ALPHA, atol=1e-12)
            and self.a[0] == 0.0
            and self.a[3] == 0.0
            and self.a[4] == 0.0
            and self.a[5] == 0.0
            and self.d[1] == 0.0
            and self.d[2] == 0.0
        )

    def __repr__(self) -> str:
        return f"URModel({self.name!r}, d={self.d.tolist()}, a={self.a.tolist()})"


# name: (d1, a2, a3, d4, d5, d6), speed limits deg/s, series
_TABLE: dict[str, tuple[tuple[float, ...], tuple[float, ...], str]] = {
    "ur3": (
        (0.1519, -0.24365, -0.21325, 0.11235, 0.08535, 0.0819),
        (180, 180, 180, 360, 360, 360),
        "cb3",
    ),
    "ur5": ((0.089159, -0.425, -0.39225, 0.10915, 0.09465, 0.0823), (180,) * 6, "cb3"),
    "ur10": (
        (0.1273, -0.612, -0.5723, 0.163941, 0.1157, 0.0922),
        (120, 120, 180, 180, 180, 180),
        "cb3",
    ),
    "ur3e": (
        (0.15185, -0.24355, -0.2132, 0.13105, 0.08535, 0.0921),
        (180, 180, 180, 360, 360, 360),
        "e",
    ),
    "ur5e": ((0.1625, -0.425, -0.3922, 0.1333, 0.0997, 0.0996), (180,) * 6, "e"),
    "ur10e": (
        (0.1807, -0.6127, -0.57155, 0.17415, 0.11985, 0.11655),
        (120, 120, 180, 180, 180, 180),
        "e",
    ),
    "ur16e": (
        (0.1807, -0.4784, -0.36, 0.17415, 0.11985, 0.11655),
        (120, 120, 180, 180, 180, 180),
        "e",
    ),
    "ur20": ((0.2363, -0.862, -0.7287, 0.201, 0.1593, 0.1543), (120, 120, 150, 210, 210, 210), "e"),
    "ur30": ((0.2363, -0.637, -0.5037, 0.201, 0.1593, 0.1543), (120, 120, 150, 210, 210, 210), "e"),
}

#: Names accepted by :func:`model`.
MODEL_NAMES: tuple[str, ...] = tuple(_TABLE)

#: Planning acceleration limit (rad/s^2) per joint: our choice, not a UR number. URScript's
#: movej defaults to a = 1.4 rad/s^2 and ur_rtde's moveJ accepts up to 40 rad/s^2 (it
#: refuses more; the arms' own limit is higher still). 8 rad/s^2 (was 4 until issue 15)
#: is what the simulated UR5 tracks within the accuracy targets at full speed: measured on
#: the demo's pick-and-place (sim, 500 Hz, with the trajectory feed-forward): joint tracking
#: error <= 0.35 mrad, peak torque 44 N m (the effort limit is 150 N m), exact waypoints
#: within 0.06 mm. It reaches the UR5's 3.14 rad/s in 0.4 s.
_DEFAULT_QDD = 8.0
_MESHES = {"ur5": "example-robot-data"}
#: Where :data:`_PAYLOAD_KG` and :data:`_RATED_REACH_M` come from.
SPEC_SOURCE = (
    "Universal Robots' technical specifications (data sheet of each arm); the UR30's 35 kg is "
    "its raised rating (30 kg at launch)"
)
#: Reach (m) as Universal Robots publishes it per arm (data sheets). It is UR's figure, not
#: a formula of the DH table: |a2| + |a3| + d5 gives it for the UR10, UR20 and UR30 but
#: 0.912 m for the UR5's 0.85 m.
_RATED_REACH_M = {
    "ur3": 0.5,
    "ur5": 0.85,
    "ur10": 1.3,
    "ur3e": 0.5,
    "ur5e": 0.85,
    "ur10e": 1.3,
    "ur16e": 0.9,
    "ur20": 1.75,
    "ur30": 1.3,
}
#: Rated payloads (kg), Universal Robots' published data sheets.
_PAYLOAD_KG = {
    "ur3": 3.0,
    "ur5": 5.0,
    "ur10": 10.0,
    "ur3e": 3.0,
    "ur5e": 5.0,
    "ur10e": 12.5,
    "ur16e": 16.0,
    "ur20": 20.0,
    "ur30": 35.0,
}
_CACHE: dict[str, URModel] = {}


def model(name: str) -> URModel:
    """The nominal model called ``name`` (one of :data:`MODEL_NAMES`, case-insensitive).

    Raises :class:`~urctl.errors.UnknownModelError` listing the valid names otherwise.
    """
    if not isinstance(name, str):
        raise UnknownModelError(repr(name), list(MODEL_NAMES))
    key = name.strip().lower().replace("-", "")
    if key not in _TABLE:
        raise UnknownModelError(name, list(MODEL_NAMES))
    if key in _OVERRIDES:
        return _OVERRIDES[key]
    if key not in _CACHE:
        (d1, a2, a3, d4, d5, d6), speeds, series = _TABLE[key]
        _CACHE[key] = URModel(
            name=key,
            d=np.array([d1, 0.0, 0.0, d4, d5, d6]),
            a=np.array([0.0, a2, a3, 0.0, 0.0, 0.0]),
            alpha=np.array(_ALPHA),
            q_offset=np.zeros(6),
            q_min=np.full(6, -_TWO_PI),
            q_max=np.full(6, _TWO_PI),
            qd_max=np.array(speeds, dtype=float) * _DEG,
            qdd_max=np.full(6, _DEFAULT_QDD),
            control_rate_hz=125.0 if series == "cb3" else 500.0,
            series=series,
            mesh_source=_MESHES.get(key),
            payload_kg=_PAYLOAD_KG.get(key),
            rated_reach_m=_RATED_REACH_M.get(key),
        )
    return _CACHE[key]


_OVERRIDES: dict[str, URModel] = {}


@contextlib.contextmanager
def using_model(name: str, m: URModel) -> Iterator[URModel]:
    """Within the block, :func:`model` answers ``m`` for ``name`` (the CLI's
    ``--calibration FILE``: every command then builds on the calibrated model)."""
    key = name.strip().lower().replace("-", "")
    if key not in _TABLE:
        raise UnknownModelError(name, list(MODEL_NAMES))
    old = _OVERRIDES.get(key)
    _OVERRIDES[key] = m
    try:
        yield m
    finally:
        if old is None:
            del _OVERRIDES[key]
        else:
            _OVERRIDES[key] = old


def from_dh(
    base: str | URModel,
    *,
    d: ArrayLike | None = None,
    a: ArrayLike | None = None,
    alpha: ArrayLike | None = None,
    q_offset: ArrayLike | None = None,
    name: str | None = None,
) -> URModel:
    """A model with a calibrated DH table, keeping ``base``'s limits and rates.

    The calibration values are the robot's own (UR stores them in ``calibration.conf``:
    ``delta_d``, ``delta_a``, ``delta_alpha``, ``delta_theta`` added to the nominal
    table). Pass the *full* corrected values here. The closed-form IK is exact only for
    UR's nominal structure (``alpha = pi/2, 0, 0, pi/2, -pi/2, 0``, zero ``a1, a4..a6,
    d2, d3``); for other tables :func:`urctl.ik` refines its closed-form seeds
    numerically on the calibrated model.
    """
    src = model(base) if isinstance(base, str) else base
    return URModel(
        name=name or f"{src.name}-calibrated",
        d=src.d if d is None else np.asarray(d, dtype=np.float64),
        a=src.a if a is None else np.asarray(a, dtype=np.float64),
        alpha=src.alpha if alpha is None else np.asarray(alpha, dtype=np.float64),
        q_offset=src.q_offset if q_offset is None else np.asarray(q_offset, dtype=np.float64),
        q_min=src.q_min,
        q_max=src.q_max,
        qd_max=src.qd_max,
        qdd_max=src.qdd_max,
        control_rate_hz=src.control_rate_hz,
        series=src.series,
        mesh_source=None,
        calibrated=True,
        home=src.home,
        payload_kg=src.payload_kg,
        rated_reach_m=src.rated_reach_m,
    )


def looks_like_degrees(values: ArrayLike) -> bool:
    """Values outside +-2 pi but within +-360: most likely degrees given as radians."""
    a = np.abs(np.asarray(values, dtype=np.float64))
    return bool(np.any(a > _TWO_PI) and np.all(a <= DEGREE_LIKE))


def check_joint_values(q: NDArray[np.float64], model: URModel, what: str = "joints") -> None:
    """Refuse joint angles outside ``model``'s limits (rad), naming the joint; hint at
    degrees when the values look like them."""
    q_min = np.asarray(model.q_min, dtype=np.float64)
    q_max = np.asarray(model.q_max, dtype=np.float64)
    bad = [j for j in range(6) if not (q_min[j] <= q[j] <= q_max[j])]
    if not bad:
        return
    j = bad[0]
    hint = (
        "; they look like degrees: give radians or pass --deg"
        if looks_like_degrees(q)
        else "; choose values inside them"
    )
    raise InvalidInputError(
        f"{what}: joint {j + 1} = {q[j]:.6g} rad is outside the {model.name}'s "
        f"limits [{q_min[j]:.4g}, {q_max[j]:.4g}] rad{hint}"
    )
