"""Cartesian straight-line motion of a frame: the position moves on the straight segment and
the orientation on the shortest rotation (the geodesic of SE(3) with the product metric),
both on one trapezoidal time profile at a set tool speed."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl import se3
from urctl.errors import InvalidInputError
from urctl.trajectory.profile import Trapezoid

Array = NDArray[np.float64]

#: A translation (m) or rotation (rad) below this takes no time.
_NEGLIGIBLE = 1e-12


class CartesianPath:
    """Straight-line motion from ``T_start`` to ``T_end`` (poses of the moving frame, e.g.
    ``T_base_tcp``), with linear speed <= ``speed`` (m/s), angular speed <= ``angular_speed``
    (rad/s) and accelerations <= ``accel`` (m/s^2) / ``angular_accel`` (rad/s^2).
    """

    def __init__(
        self,
        T_start: ArrayLike,
        T_end: ArrayLike,
        *,
        speed: float = 0.25,
        angular_speed: float = 1.0,
        accel: float = 1.0,
        angular_accel: float = 4.0,
    ) -> None:
        if min(speed, angular_speed, accel, angular_accel) <= 0:
            raise InvalidInputError("Cartesian speeds and accelerations must be positive")
        self.T_start = se3.validate_pose(T_start, "path start").copy()
        self.T_end = se3.validate_pose(T_end, "path end").copy()
        self.dp = self.T_end[:3, 3] - self.T_start[:3, 3]
        self.dr = se3.so3_log(self.T_start[:3, :3].T @ self.T_end[:3, :3])  # in start frame
        length = float(np.linalg.norm(self.dp))
        angle = float(np.linalg.norm(self.dr))
        # Path parameter s in [0, 1]: choose its limits so both parts respect theirs. Motions
        # below _NEGLIGIBLE (m or rad) take no time (dividing by them would overflow).
        moves, turns = length > _NEGLIGIBLE, angle > _NEGLIGIBLE
        vs = min(speed / length if moves else np.inf, angular_speed / angle if turns else np.inf)
        acs = min(accel / length if moves else np.inf, angular_accel / angle if turns else np.inf)
        self.length_m = length
        self.angle_rad = angle
        if not np.isfinite(vs):  # no motion: a zero-length profile (duration 0, not 2 s)
            self.profile = Trapezoid(0.0, 1.0, 1.0)
        else:
            self.profile = Trapezoid(1.0, vs, acs)

    @property
    def duration(self) -> float:
        return self.profile.duration

    def pose_at_s(self, s: float) -> Array:
        T = np.empty((4, 4))
        T[:3, :3] = self.T_start[:3, :3] @ se3.so3_exp(s * self.dr)
        T[:3, 3] = self.T_start[:3, 3] + s * self.dp
        T[3] = (0.0, 0.0, 0.0, 1.0)
        return T

    def sample(self, t: float) -> tuple[Array, Array]:
        """Pose ``(4, 4)`` and body twist ``[v; w]`` of the moving frame at time ``t`` (s).

        The twist is expressed in the moving frame itself (body twist), m/s and rad/s.
        """
        if t >= self.duration:  # exactly the end pose (exp(log(R)) is off by round-off)
            return self.T_end.copy(), np.zeros(6)
        s, sd = self.profile.at(t)
        T = self.pose_at_s(s)
        R = T[:3, :3]
        out = np.empty(6)
        out[:3] = R.T @ (sd * self.dp)
        # R(s) = R0 exp(s [dr]) so the body angular velocity is s' dr (dr is its own axis).
        out[3:] = sd * self.dr
        return T, out


class PolylinePath:
    """Constant-speed motion of a frame along a polyline of positions with a fixed
    orientation (a pen stroke): one trapezoidal profile over the whole arc length, so the
    speed stays at ``speed`` (m/s) through the vertices and ramps only at the ends.

    ``points`` are ``(n, 3)`` positions (m) in the same frame as ``R`` (3x3) and the poses
    returned; the path starts at ``points[0]``.
    """

    def __init__(
        self, points: ArrayLike, R: ArrayLike, *, speed: float = 0.05, accel: float = 0.5
    ) -> None:
        if speed <= 0 or accel <= 0:
            raise InvalidInputError("pen speed and acceleration must be positive")
        P = np.asarray(points, dtype=np.float64)
        if P.ndim != 2 or P.shape[1] != 3 or len(P) < 1 or not np.all(np.isfinite(P)):
            raise InvalidInputError("a polyline path needs finite (n, 3) points")
        self.points = P
        self.R = np.asarray(R, dtype=np.float64)
        seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
        self.cum = np.concatenate([[0.0], np.cumsum(seg)])
        self.length_m = float(self.cum[-1])
        self.profile = Trapezoid(self.length_m, speed, accel)
        self.T_start = self.pose_at_length(0.0)
        self.T_end = self.pose_at_length(self.length_m)

    @property
    def duration(self) -> float:
        return self.profile.duration

    def pose_at_length(self, s: float) -> Array:
        T = np.eye(4)
        T[:3, :3] = self.R
        T[:3, 3] = self._point(s)[0]
        return T

    def _point(self, s: float) -> tuple[Array, Array]:
        if len(self.points) == 1 or self.length_m == 0.0:
            return self.points[0], np.zeros(3)
        i = int(np.searchsorted(self.cum, s, side="right") - 1)
        i = min(max(i, 0), len(self.points) - 2)
        L = self.cum[i + 1] - self.cum[i]
        u = 0.0 if L <= 0 else (s - self.cum[i]) / L
        d = self.points[i + 1] - self.points[i]
        return self.points[i] + u * d, (d / L if L > 0 else np.zeros(3))

    def sample(self, t: float) -> tuple[Array, Array]:
        """Pose and body twist ``[v; w]`` (in the moving frame) at time ``t``."""
        s, sd = self.profile.at(t)
        p, tangent = self._point(s)
        T = np.empty((4, 4))
        T[:3, :3] = self.R
        T[:3, 3] = p
        T[3] = (0.0, 0.0, 0.0, 1.0)
        out = np.zeros(6)
        out[:3] = self.R.T @ (sd * tangent)
        return T, out
