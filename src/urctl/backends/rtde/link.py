"""``RtdeLink``: how :class:`~urctl.backends.rtde.RtdeRobot` talks to a controller.

servoJ tracking (lookahead, gain, rate), the ports probed before connecting, the
interfaces (ur_rtde's or a stand-in), captured library output, the stall detection windows
and the controller's watchdog: one frozen object, checked once where it is built, with one
home for each default. What the arm may do (model, tool, speed cap, gripper output) stays
with the robot.

Environment: ``URCTL_RTDE_STALL_S`` (seconds) replaces the defaults of both detection
windows (``stall_periods`` worth and ``max_stream_gap_s``), for clients that cannot keep
50 ms timing (a loaded machine, the tests running ``urctl controller`` next to other
jobs); explicit values win.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from urctl.backends.rtde.interfaces import RtdeInterfaces
from urctl.backends.rtde.limits import check_range
from urctl.backends.rtde.probe import DASHBOARD_PORT, RTDE_PORT, SCRIPT_PORT
from urctl.errors import InvalidInputError

__all__ = ["MAX_STREAM_GAP_S", "STALL_WINDOW_S", "RtdeLink", "env_window"]

#: Largest gap (s) between two servo targets while the arm moves before the stream counts
#: as stalled (the client fell behind; a garbage-collection pause, a busy machine).
MAX_STREAM_GAP_S = 0.05
#: Default stall/stale detection window (s): the measured joints frozen, or the RTDE
#: timestamp not advancing, for this long. 50 ms, not less: on a loaded client machine the
#: receive thread can miss 20-40 ms of packets without anything being wrong.
STALL_WINDOW_S = 0.05


def env_window() -> float | None:
    """``URCTL_RTDE_STALL_S`` (s) when set to a number in [0.01, 10], else ``None``."""
    raw = os.environ.get("URCTL_RTDE_STALL_S")
    if raw is None or not raw.strip():
        return None
    try:
        v = float(raw)
    except ValueError:
        raise InvalidInputError(
            f"URCTL_RTDE_STALL_S must be a number of seconds, got {raw!r}"
        ) from None
    check_range(v, 0.01, 10.0, "URCTL_RTDE_STALL_S (s)")
    return v


@dataclass(frozen=True)
class RtdeLink:
    """The connection settings of :class:`~urctl.backends.rtde.RtdeRobot` (checked here).

    Attributes:
        lookahead_time: servoJ lookahead (s), 0.03-0.2 (smoother, more lag).
        gain: servoJ proportional gain, 100-2000.
        frequency: servo rate (Hz); ``None`` detects it (500 e-Series, 125 CB3).
        rtde_port, dashboard_port, script_port: ports probed before connecting (ur_rtde itself
            uses the fixed defaults); ``None`` skips probing that port.
        connect_timeout_s: time allowed for the probe (s).
        interfaces: factories with ur_rtde's signatures (tests pass the stand-in's classes);
            ``None``: ``urctl.backends.rtde.INTERFACE_FACTORY`` if set, else ur_rtde itself.
        probe: probe the ports first (``None``: only when the interfaces are ur_rtde's).
        stall_periods: the stream counts as stalled when the measured joints stay frozen (or
            the robot's timestamp stops) for this many consecutive periods while commanded
            to move (``None``: :data:`STALL_WINDOW_S` worth, at least 3 periods).
        max_stream_gap_s: largest time between two servo targets while moving (s; ``None``:
            :data:`MAX_STREAM_GAP_S`).
        capture_output: capture what the library prints on fd 1/2
            (:mod:`urctl.backends.rtde.capture`) into the fault messages and the
            ``library_output`` events (``None``: for ur_rtde's own interfaces).
        watchdog_hz: ``setWatchdog`` at this frequency (Hz) on connecting: the control
            script stops when the client writes nothing for 1/``watchdog_hz`` s; the caller
            then keeps it fed while it plans (``RtdeRobot.kick_watchdog``). ``None``: none
            (:class:`~urctl.backends.rtde.SupervisedRtdeRobot` sets
            :data:`~urctl.backends.rtde.WATCHDOG_HZ` then).
    """

    lookahead_time: float = 0.1
    gain: float = 300.0
    frequency: float | None = None
    rtde_port: int = RTDE_PORT
    dashboard_port: int | None = DASHBOARD_PORT
    script_port: int | None = SCRIPT_PORT
    connect_timeout_s: float = 5.0
    interfaces: RtdeInterfaces | tuple[Callable[..., Any], ...] | None = None
    probe: bool | None = None
    stall_periods: int | None = None
    max_stream_gap_s: float | None = None
    capture_output: bool | None = None
    watchdog_hz: float | None = None

    def __post_init__(self) -> None:
        check_range(self.lookahead_time, 0.03, 0.2, "lookahead_time (s)")
        check_range(self.gain, 100.0, 2000.0, "gain")
        if self.frequency is not None:
            check_range(self.frequency, 1.0, 500.0, "frequency (Hz)")
        check_range(self.connect_timeout_s, 0.1, 60.0, "connect_timeout_s (s)")
        if self.max_stream_gap_s is not None:
            check_range(self.max_stream_gap_s, 0.001, 10.0, "max_stream_gap_s (s)")
        n = self.stall_periods
        if n is not None and (isinstance(n, bool) or not isinstance(n, int) or n < 2):
            raise InvalidInputError(f"stall_periods must be an integer >= 2, got {n!r}")
        if self.watchdog_hz is not None:
            check_range(self.watchdog_hz, 0.1, 100.0, "watchdog_hz (Hz)")

    @property
    def ports(self) -> tuple[int, int | None, int | None]:
        """``(rtde_port, dashboard_port, script_port)``, as the probe takes them."""
        return (self.rtde_port, self.dashboard_port, self.script_port)

    def stream_gap_s(self) -> float:
        """:attr:`max_stream_gap_s`, else ``URCTL_RTDE_STALL_S``, else :data:`MAX_STREAM_GAP_S`
        (the environment is checked either way: a bad value is refused before connecting)."""
        window = env_window()
        if self.max_stream_gap_s is not None:
            return float(self.max_stream_gap_s)
        return window if window is not None else MAX_STREAM_GAP_S

    def stall_count(self, control_period: float) -> int:
        """:attr:`stall_periods`, else the periods of ``control_period`` (s) in
        ``URCTL_RTDE_STALL_S`` or :data:`STALL_WINDOW_S`, at least 3."""
        if self.stall_periods is not None:
            return self.stall_periods
        return max(3, round((env_window() or STALL_WINDOW_S) / control_period))
