"""Scalar trapezoidal velocity profile: the time-optimal rest-to-rest motion under speed and
acceleration bounds, used for joint moves and for the path parameter of Cartesian paths."""

from __future__ import annotations

import math
from dataclasses import dataclass

from urctl.errors import InvalidInputError


@dataclass(frozen=True)
class Trapezoid:
    """Rest-to-rest motion over ``distance`` (>= 0) with peak speed ``vmax`` and acceleration
    ``amax``.

    Becomes a triangle when the distance is too short to reach ``vmax``. Units are the
    caller's (metres or radians, per second).
    """

    distance: float
    vmax: float
    amax: float

    def __post_init__(self) -> None:
        if not (self.vmax > 0 and self.amax > 0) or not math.isfinite(self.vmax * self.amax):
            raise InvalidInputError("trajectory speed and acceleration limits must be positive")
        if self.distance < 0 or not math.isfinite(self.distance):
            raise InvalidInputError("trajectory distance must be finite and >= 0")
        # Derived values, computed once: at() runs every control period.
        v = min(self.vmax, math.sqrt(self.distance * self.amax))
        T = (
            0.0
            if self.distance == 0.0
            else 2.0 * v / self.amax + (self.distance - v * v / self.amax) / v
        )
        object.__setattr__(self, "_v", v)
        object.__setattr__(self, "_ta", v / self.amax)
        object.__setattr__(self, "_T", T)

    @property
    def peak_speed(self) -> float:
        return self._v  # type: ignore[attr-defined, no-any-return]

    @property
    def t_accel(self) -> float:
        return self._ta  # type: ignore[attr-defined, no-any-return]

    @property
    def duration(self) -> float:
        return self._T  # type: ignore[attr-defined, no-any-return]

    def at(self, t: float) -> tuple[float, float]:
        """Position and speed at time ``t`` (clamped to ``[0, duration]``)."""
        T = self.duration
        if T == 0.0 or t >= T:
            return self.distance, 0.0
        if t <= 0.0:
            return 0.0, 0.0
        v, ta, a = self.peak_speed, self.t_accel, self.amax
        if t < ta:
            return 0.5 * a * t * t, a * t
        if t <= T - ta:
            return 0.5 * a * ta * ta + v * (t - ta), v
        r = T - t
        return self.distance - 0.5 * a * r * r, a * r


def synchronized_duration(distances: list[float], vmax: list[float], amax: list[float]) -> float:
    """Shortest duration in which every axis can do its own distance (the slowest axis's)."""
    return max(
        (Trapezoid(abs(d), v, a).duration for d, v, a in zip(distances, vmax, amax, strict=True)),
        default=0.0,
    )
