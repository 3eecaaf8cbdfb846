"""A real Universal Robots arm (or URSim) over RTDE, through ur_rtde.

Needs the ``robot`` extra (``pip install 'urctl[robot]'``: the ``ur-rtde`` package, imported
as ``rtde_control``, ``rtde_receive`` and ``rtde_io``); the import is lazy, so ``import urctl``
works without it. No physical robot or URSim was attached while this package was written:
it is tested end to end through the real ur_rtde against ``urctl controller`` (an emulator
of the controller's RTDE, dashboard and script ports; ``tests/test_backend_rtde_e2e.py``)
and, for fast unit tests, against ``tests/rtde_standin.py``, an in-process stand-in with
ur_rtde's call signatures (``RTDEControlInterface`` / ``RTDEReceiveInterface`` /
``RTDEIOInterface``).

Units: radians, rad/s, rad/s^2, seconds, metres. Joint targets are in the robot's joint
order (shoulder_pan ... wrist_3); poses are UR pose vectors ``[x, y, z, rx, ry, rz]`` of the
TCP in ``base`` (what the pendant shows).

How the :class:`~urctl.backends.base.Robot` protocol maps to ur_rtde:

- :meth:`RtdeRobot.servo` streams one target per control period: the previous servoJ's
  outcome collected and the fault check, ``servoJ(q, 0, 0, period, lookahead_time, gain)``
  handed to a worker thread (ur_rtde ignores servoJ's speed and acceleration), the stall
  check, a sleep and ``waitPeriod(t_start)``. The period is the caller's whole loop
  iteration, on a fixed schedule ``t0 + k * period``; a late call skips the periods it
  missed (never a burst of targets). Robot time is the controller's RTDE ``timestamp``. The rate is the
  controller's (500 Hz e-Series, 125 Hz CB3), from the controller version (the rule ur_rtde
  uses; never ``getStepTime``, which answers 0.0 at first and on CB3) unless ``frequency``
  is given.
- :meth:`RtdeRobot.move_joints` (the ``ik`` scheme; :class:`~urctl.control.Controller`
  calls it because the backend is :class:`~urctl.backends.base.SupportsNativeJointMoves`) sends ``servoStop`` first, then an
  asynchronous ``moveJ`` per waypoint, capped at ``speed_fraction`` of the model's joint
  speed limit and at ur_rtde's own 3.14 rad/s / 40 rad/s^2 (above them it raises), and
  polls it once per control period with the same fault checks.
- Blocking commands (ur_rtde waits up to 300 s for the script's "done") and servoJ run on
  worker threads while the state is checked every period; a fault ends the wait.
- What ur_rtde prints from C++ is captured (:mod:`~urctl.backends.rtde.capture`) into the
  fault messages and ``library_output`` events. After a lost link the interfaces are
  disconnected in parallel (``close()`` within 0.9 s; ur_rtde's own reconnecting is stopped)
  and the program is stopped through the dashboard (:mod:`~urctl.backends.rtde.dashboard`).
- Faults (:mod:`urctl.backends.rtde.status`) are found at the check of the period in which
  the robot reports them; the arm is stopped (``servoStop`` / ``stopJ``), a ``fault`` event
  is recorded and :class:`~urctl.errors.RobotFaultError` is raised. After a fault the
  object sends no motion command any more (``stop()`` is a no-op, ``servo`` re-raises).
  An exception from a ur_rtde call is a fault too: ``RuntimeError`` or ``OSError`` (a lost
  link) is ``disconnect``; any other (``ValueError`` for ur_rtde's ``std::range_error`` /
  ``std::invalid_argument``, ``TypeError``, ``IndexError``, ...) is ``command_rejected``,
  after which the arm is stopped. A failed state read outside a command is a
  ``BackendError``. A stopped program whose cause (Remote Control off) the dashboard tells is
  reported as such; the speed slider below 100 % is a fault.
- Every joint target is checked against the model's joint limits (and the streamed step
  against ``speed_fraction`` of the speed limits) before it is sent; a bad target is
  refused and nothing is sent.

:func:`connect` (what ``make_backend("rtde")`` and the CLI use) runs ur_rtde in a supervised
child process (:class:`SupervisedRtdeRobot`, :mod:`~urctl.backends.rtde.supervised`): a
crash inside the library (1.6.5's SIGSEGV when a link comes back within its immediate
reconnect), a frozen child or a lost link is one ``disconnect`` fault; the child is
killed, the program stopped through the dashboard, and the controller's watchdog
(``setWatchdog`` at :data:`WATCHDOG_HZ`) stops the script by itself when nobody can reach
it.

Modules:

- :mod:`~urctl.backends.rtde.supervised`, :mod:`~urctl.backends.rtde.child`,
  :mod:`~urctl.backends.rtde.wire`: ur_rtde in a child process, and what crosses to it.
- :mod:`~urctl.backends.rtde.probe`: :func:`probe_controller`, the ports checked from
  Python with socket timeouts (an RTDE protocol handshake and version request on 30004, the
  dashboard banner on 29999, a connect to the script port 30003), because ur_rtde's
  constructors hold the GIL and can block indefinitely on a port that accepts but does not
  answer. Connection problems fail within ``connect_timeout_s`` with one line naming the
  host and what to check.
- :mod:`~urctl.backends.rtde.interfaces`: ur_rtde's three interfaces (or a stand-in).
- :mod:`~urctl.backends.rtde.limits`: what is refused before anything is sent.
- :mod:`~urctl.backends.rtde.status`: faults read from the robot's state (protective,
  emergency and safeguard stops, lost connection, stalled stream, stopped script).
- :mod:`~urctl.backends.rtde.capture`: ur_rtde's console output, captured.
- :mod:`~urctl.backends.rtde.dashboard`: dashboard queries from Python with timeouts.
- :mod:`~urctl.backends.rtde.link`: :class:`RtdeLink`, the connection settings (servoJ
  tracking, ports, interfaces, detection windows, watchdog), checked once.
- :mod:`~urctl.backends.rtde.robot`: :class:`RtdeRobot`, the backend.

Testing hook: :func:`set_interface_factory` (or this package's attribute
``INTERFACE_FACTORY``) makes every ``RtdeRobot`` built without ``RtdeLink.interfaces`` use the given
factory, which is how the CLI tests drive ``urctl move/pick-place/draw/teach --backend rtde``
in-process against the stand-in.

The simulator preview that runs a plan before it goes to the robot is above the tasks, in
:mod:`urctl.runs.preview`.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from urctl.backends.rtde.interfaces import RtdeInterfaces
from urctl.backends.rtde.limits import SPEED_CHECK_SLACK, STEP_CHECK_SLACK_RAD
from urctl.backends.rtde.link import MAX_STREAM_GAP_S, RtdeLink
from urctl.backends.rtde.probe import (
    DASHBOARD_PORT,
    RTDE_PORT,
    SCRIPT_PORT,
    ControllerInfo,
    probe_controller,
)
from urctl.backends.rtde.robot import ControlMode, RtdeArgs, RtdeRobot
from urctl.backends.rtde.session import WATCHDOG_HZ
from urctl.backends.rtde.supervised import SupervisedRtdeRobot

__all__ = [
    "DASHBOARD_PORT",
    "INTERFACE_FACTORY",
    "MAX_STREAM_GAP_S",
    "RTDE_PORT",
    "SCRIPT_PORT",
    "SPEED_CHECK_SLACK",
    "STEP_CHECK_SLACK_RAD",
    "WATCHDOG_HZ",
    "ControlMode",
    "ControllerInfo",
    "RtdeInterfaces",
    "RtdeLink",
    "RtdeRobot",
    "SupervisedRtdeRobot",
    "connect",
    "probe_controller",
    "set_interface_factory",
]

if TYPE_CHECKING:
    from typing_extensions import Unpack

#: When set, :class:`RtdeRobot` objects built without ``RtdeLink.interfaces`` call this to get
#: their interface factories (tests point it at the stand-in). See :func:`set_interface_factory`.
INTERFACE_FACTORY: Callable[[], RtdeInterfaces] | None = None


def set_interface_factory(factory: Callable[[], RtdeInterfaces] | None) -> None:
    """Make every later ``RtdeRobot(...)`` without ``RtdeLink.interfaces`` use ``factory()`` instead
    of ur_rtde (``None`` restores ur_rtde). For tests and dry runs; the ports are not
    probed then."""
    global INTERFACE_FACTORY
    INTERFACE_FACTORY = factory


def connect(model: Any, host: str, **kwargs: Unpack[RtdeArgs]) -> RtdeRobot | SupervisedRtdeRobot:
    """The robot at ``host`` (``kwargs``: :class:`RtdeRobot`'s): ur_rtde in a supervised
    child process (:class:`SupervisedRtdeRobot`: a crash in the library is a ``disconnect``
    fault, the controller's watchdog is set), unless ``link.interfaces`` is given,
    :data:`INTERFACE_FACTORY` is set (a stand-in: in this process) or the environment sets
    ``URCTL_RTDE_IN_PROCESS=1`` (ur_rtde in this process, no watchdog)."""
    link = kwargs.get("link") or RtdeLink()
    in_process = os.environ.get("URCTL_RTDE_IN_PROCESS", "").strip() not in ("", "0")
    if link.interfaces is not None or INTERFACE_FACTORY is not None or in_process:
        return RtdeRobot(model, host, **kwargs)
    from urctl.backends.rtde.limits import check_range  # the cheap checks before a process
    from urctl.errors import InvalidInputError
    from urctl.models import URModel

    if not isinstance(model, URModel):
        raise InvalidInputError("model must be a urctl URModel, e.g. urctl.model('ur5e')")
    if not isinstance(host, str) or not host.strip():
        raise InvalidInputError(
            "the robot host must be an IP address or name, e.g. --host 192.168.1.10"
        )
    if "speed_fraction" in kwargs:
        check_range(kwargs["speed_fraction"], 0.0, 1.0, "speed_fraction", open_low=True)
    return SupervisedRtdeRobot(model, host, **kwargs)
