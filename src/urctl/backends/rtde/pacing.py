"""The control period's schedule for :class:`~urctl.backends.rtde.RtdeRobot`: where each
period starts on the fixed grid ``t0 + k * period``, what a late call does, and how the
end of a period is waited for. Pure timing: no ur_rtde calls here.
"""

from __future__ import annotations

import math
import time as _time
from datetime import timedelta
from typing import Any

__all__ = [
    "WAIT_SPIN_S",
    "no_call",
    "period_start",
    "seconds",
    "sleep_until_spin",
    "trapezoid_time",
]

#: How long (s) before a period's end the wait stops sleeping and lets ur_rtde's waitPeriod
#: spin (its precise end; the sleep before it may wake this much late without harm).
WAIT_SPIN_S = 0.0002


def seconds(dt: Any) -> float:
    """A steady-clock value or difference (ur_rtde gives ``timedelta``) in seconds."""
    return dt.total_seconds() if isinstance(dt, timedelta) else float(dt)


def period_start(t_open: Any, now: Any, dt_td: timedelta, period: float) -> tuple[Any, float]:
    """The start of the period a call at ``now`` goes into, and how late (s) the call came
    after the open period's start ``t_open`` (both steady-clock ``timedelta``s).

    A call that missed its period altogether (``m >= 1`` periods late) skips the ``m``
    periods it missed: it is sent in the period ``now`` falls in and the schedule goes on
    from there, on the same grid. So at most one target goes out per period, never a
    burst of the missed ones (the arm would see several steps in one of its cycles, up to
    several times the checked speed), and the time lost is the missed periods, no more
    (restarting the schedule at ``now`` would also lose the phase)."""
    late = seconds(now - t_open)
    t_start = t_open
    if late >= period:
        t_start = t_open + dt_td * int(late / period)
        if seconds(now - t_start) >= period:  # float rounding at the edge
            t_start = t_start + dt_td
    return t_start, late


def sleep_until_spin(t_start: Any, period: float) -> None:
    """Sleep (no CPU) until :data:`WAIT_SPIN_S` before the end of the period that started at
    ``t_start`` (steady clock, the clock of ``time.monotonic`` and of ur_rtde's
    ``initPeriod``). ur_rtde's waitPeriod spins the last ~1 ms of every period, half a core
    at 500 Hz, taken from the controller and everyone else on a small machine."""
    left = seconds(t_start) + period - WAIT_SPIN_S - _time.monotonic()
    if left > 0.0:
        _time.sleep(left)


def no_call(*args: Any) -> None:
    """Placeholder for the real-time command not handed over yet."""


def trapezoid_time(distance: float, v: float, a: float) -> float:
    """Duration (s) of a rest-to-rest move over ``distance`` (rad) at speed ``v`` and
    acceleration ``a`` (trapezoidal, or triangular when short)."""
    if distance <= 0.0:
        return 0.0
    if distance >= v * v / a:
        return distance / v + v / a
    return 2.0 * math.sqrt(distance / a)
