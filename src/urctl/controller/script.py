"""The register protocol of ur_rtde's ``rtde_control.script``, emulated (the script's own
text is not interpreted; other programs run on :mod:`urctl.controller.urscript`).

ur_rtde uploads ``rtde_control.script`` on port 30003 and then talks to it through RTDE
registers (read from the script text shipped in ur_rtde 1.6.x):

- the command id in ``input_int_register_0`` (0 = none), its arguments in
  ``input_double_register_0..``, the async flag of moves and stops in
  ``input_int_register_1``;
- ``output_int_register_0``: 1 ready for a command, 2 done with it. Real-time commands
  (servoJ 11, speedJ 9, getStepTime 26, ...) are processed and answered 1 at once; the
  others are processed once (the script blocks inside a synchronous move) and answered 2,
  and the client then writes 0, which the script answers 1;
- ``output_int_register_2``: the async progress word: bits 24-30 the operation id (counts
  up when an async operation starts), bits 16-23 a write counter, bit 15 set while an async
  operation runs, bits 0-14 its progress.

Emulated commands: moveJ 1, moveJ_IK 2, moveL 3, moveL_FK 4 (sync and async), speedJ 9,
servoJ 11, speedStop 15, servoStop 16, teachMode 18, endTeachMode 19, getStepTime 26,
setTcp 29, triggerProtectiveStop 31, stopL 33 and stopJ 34 (both as ``stopj``),
setWatchdog 35 (kickWatchdog 24 is any write of the command register), getTCPOffset 40,
stopScript 255. A move the script cannot carry out (no IK solution, a singular line)
stops the program, as a URScript runtime error does. Any other command is answered as done (or
ready, if real-time) without effect, and named once in the controller's log.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from urctl.controller.motion import (
    CartesianMove,
    JointMove,
    JointStop,
    MotionError,
    SpeedJ,
    nearest_ik,
    servo_step,
)
from urctl.controller.state import ControllerState
from urctl.kinematics.fk import fk
from urctl.models import URModel
from urctl.se3 import pose_from_vector

Array = NDArray[np.float64]
log = logging.getLogger("urctl.controller")

MOVEJ = 1
MOVEJ_IK = 2
MOVEL = 3
MOVEL_FK = 4
SPEEDJ = 9
SERVOJ = 11
SPEED_STOP = 15
SERVO_STOP = 16
TEACH_MODE = 18
END_TEACH_MODE = 19
GET_STEPTIME = 26
SET_TCP = 29
PROTECTIVE_STOP = 31
STOPL = 33
STOPJ = 34
SET_WATCHDOG = 35
GET_TCP_OFFSET = 40
STOP_SCRIPT = 255
#: The script's real-time command ids (processed every cycle, answered "ready").
REALTIME = frozenset({24, 11, 9, 10, 6, 25, 26, 27, 38, 58, 66, 67, 68, 69, 70, 71})
#: servoStop's default deceleration when the client sends none (rad/s^2).
DEFAULT_STOP_DECEL = 10.0
READY, DONE = 1, 2


class ControlScript:
    """The running ``rtde_control`` script: reads the command registers each control period
    and produces the commanded joints (:attr:`q_cmd`, :attr:`qd_cmd`).

    ``on_protective_stop`` is called for triggerProtectiveStop and for a moveJ or servoJ
    target outside ``q_limits`` (the controller owns the safety state).
    """

    def __init__(
        self,
        state: ControllerState,
        q0: Array,
        qd_max: Array,
        period: float,
        on_protective_stop: Callable[[str], None],
        q_limits: tuple[Array, Array] | None = None,
        model: URModel | None = None,
    ) -> None:
        self.model = model
        self.state = state
        self.period = period
        self.qd_max = np.asarray(qd_max, dtype=np.float64)
        self.q_limits = q_limits
        self.q_cmd = np.asarray(q0, dtype=np.float64).copy()
        self.qd_cmd = np.zeros(6)
        self.T_tool0_tcp = np.eye(4)
        self.tcp_offset = [0.0] * 6  # the pose vector setTcp gave (RTDE tcp_offset)
        #: setWatchdog's minimum frequency (Hz) for writes of input_int_register_0; 0 = off.
        self.watchdog_hz = 0.0
        self.teach = False
        self.servo_target: Array | None = None
        self.qd_servo = np.zeros(6)  # the servo stream's filtered velocity (rad/s)
        self.motion: Any = None  # JointMove / JointStop running (sync or async)
        self.blocking = False  # the script is inside a synchronous command
        self.motion_async = False
        self.executing = False
        self._async_wr = 0
        self._async_op = 0
        self._unknown: set[int] = set()
        self._on_protective_stop = on_protective_stop
        self.servo_arrivals: list[float] = []
        #: A URScript program run by the interpreter (:mod:`urctl.controller.urscript`)
        #: instead of the register protocol; the last one stays for inspection.
        self.program: Any = None
        self.compile_error: Any = None  # the last program's compile error, if it had one

    # ------------------------------------------------------------------ program
    def start(self, q: Array) -> None:
        """A freshly uploaded script starts: ready for a command, nothing moving."""
        self.state.program_running = True
        self.state.program_name = "rtde_control"
        self.program = None
        self.state.servo_latest = None
        self.executing = False
        self.blocking = False
        self.motion = None
        self.servo_target = None
        self.teach = False
        self.watchdog_hz = 0.0
        self.hold(q)
        self._async_write(-1)  # reset_async_progress()
        self.state.out_int[0] = READY

    def stop(self, q: Array, reason: str = "stopScript") -> None:
        """The program stops (stopScript, dashboard stop, a safety stop): motion ends where
        the arm is. The registers keep their last values, as on the real controller.
        A running program's stop is counted under ``reason`` (``state.program_stops``)."""
        if self.state.program_running:
            stops = self.state.program_stops
            stops[reason] = stops.get(reason, 0) + 1
        self.state.program_running = False
        if self.program is not None:
            self.program.stop()
        if self.motion is not None and self.motion_async:
            self._async_write(-1)
        self.motion = None
        self.blocking = False
        self.servo_target = None
        self.teach = False
        self.hold(q)

    def start_program(self, program: Any, q: Array) -> None:
        """A URScript program starts (it replaces a running program): the interpreter runs
        it from the next period on (:meth:`tick`)."""
        self.stop(q, "replaced by a new program")
        self.program = program
        self.state.program_running = True
        self.state.program_name = program.name
        self.watchdog_hz = 0.0

    def _tick_program(self, q_meas: Array) -> None:
        prog = self.program
        prog.tick(q_meas)
        self.q_cmd, self.qd_cmd = prog.q_cmd.copy(), prog.qd_cmd.copy()
        if not prog.running:
            self.state.program_running = False

    def hold(self, q: Array) -> None:
        self.q_cmd = np.asarray(q, dtype=np.float64).copy()
        self.qd_cmd = np.zeros(6)

    # ------------------------------------------------------------------ one period
    def tick(self, q_meas: Array) -> None:
        """One control period: read the command registers (if the program runs and may
        move) and advance the commanded joints."""
        st = self.state
        if not st.program_running:
            return
        if not st.can_move:
            # a safety stop stops the program through the controller; until then hold
            self.hold(q_meas)
            return
        if self.program is not None:
            self._tick_program(q_meas)
            return
        self._read_command(q_meas)
        self._advance(q_meas)

    def _read_command(self, q_meas: Array) -> None:
        st = self.state
        if self.blocking:
            if self.motion is None or self.motion.done:
                self.blocking = False
                self.motion = None
                st.out_int[0] = DONE
            return
        cmd = st.in_int(0)
        if cmd != SERVOJ and st.servo_latest is not None and self.servo_target is not None:
            # A servoJ target and the next command arrived within one period (a busy
            # machine delivers the client's packets in bursts): follow that last target
            # this period and read the command in the next one, as the real controller,
            # which samples every packet in its own period, would have.
            target, st.servo_latest = st.servo_latest, None
            if self._within_limits(target):
                self.servo_target = target
            return
        if cmd in REALTIME:
            if cmd == SERVOJ:
                st.servo_latest = None
            self._realtime(cmd)
            st.out_int[0] = READY
        elif cmd == 0:
            self.executing = False
            st.out_int[0] = READY
        elif not self.executing:
            self.executing = True
            self._process(cmd, q_meas)

    def _advance(self, q_meas: Array) -> None:
        if self.teach:
            self.hold(q_meas)  # freedrive: the arm goes where the hand puts it
            return
        dt = self.period
        if self.motion is not None:
            try:
                self.q_cmd, self.qd_cmd = self.motion.step(dt)
            except MotionError as exc:
                self._runtime_error(str(exc), q_meas)
                return
            if self.motion.done and not self.blocking:
                if self.motion_async:
                    self._async_write(-1)  # signal_async_operation_finished()
                self.motion = None
        elif self.servo_target is not None:
            qd_max = self.qd_max * max(self.state.speed_slider, 0.0)
            self.q_cmd, self.qd_cmd = servo_step(self.q_cmd, self.servo_target, qd_max, dt)
            # the stream's velocity seen through servoj's lookahead (a first-order filter
            # with the lookahead time): what a stop decelerates from, not one period's jump
            tau = min(max(self.state.in_double(9), 0.03), 0.2)
            self.qd_servo += (self.qd_cmd - self.qd_servo) * min(1.0, dt / tau)
        else:
            self.qd_cmd = np.zeros(6)

    # ------------------------------------------------------------------ commands
    def _args(self, n: int) -> Array:
        return np.array([self.state.in_double(i) for i in range(n)])

    def _realtime(self, cmd: int) -> None:
        st = self.state
        if cmd == SERVOJ:
            target = self._args(6)
            if not self._within_limits(target):
                # Unsure: UR answers a servo target beyond the joint limits with a protective
                # stop (joint position limit); the exact code is not emulated.
                self._on_protective_stop("servoJ target outside the joint limits")
                return
            if self.servo_target is None:  # servo thread starts; a running move ends
                self._end_motion()
                self.qd_servo = self.qd_cmd.copy()
            self.servo_target = target
        elif cmd == SPEEDJ:
            if not isinstance(self.motion, SpeedJ):
                self._end_motion()
                self.servo_target = None
                self.motion = SpeedJ(self.q_cmd, self.qd_cmd)
                self.motion_async = False
            s = self.state.speed_slider
            self.motion.set(self._args(6) * s, st.in_double(6) * s * s)
        elif cmd == GET_STEPTIME:
            # rtde_control.script's "$5.4 step_time = get_steptime()": ur_rtde strips lines
            # tagged for newer controllers, so CB3 and PolyScope < 5.4 answer 0.0.
            st.out_double[0] = self.period if st.version[:2] >= (5, 4) else 0.0
        elif cmd not in self._unknown:
            self._unknown.add(cmd)
            log.info("real-time command %d is not emulated (answered ready)", cmd)

    def _process(self, cmd: int, q_meas: Array) -> None:
        st = self.state
        done = True
        if cmd == MOVEJ:
            q, v, a = self._args(6), st.in_double(6), st.in_double(7)
            is_async = st.in_int(1) == 1
            if not self._within_limits(q):
                # Unsure: UR stops a movej to a target beyond the joint limits with a
                # protective stop (joint position limit); the exact code is not emulated.
                self._on_protective_stop("moveJ target outside the joint limits")
                return
            self._end_motion()
            self.servo_target = None
            s = st.speed_slider
            done = self._start(JointMove(self.q_cmd, q, v * s, a * s * s), is_async)
        elif cmd in (MOVEJ_IK, MOVEL, MOVEL_FK) and self.model is not None:
            target, v, a = self._args(6), st.in_double(6), st.in_double(7)
            is_async = st.in_int(1) == 1
            self._end_motion()
            self.servo_target = None
            s = st.speed_slider
            motion: JointMove | CartesianMove
            try:
                if cmd == MOVEJ_IK:
                    T_goal = pose_from_vector(target) @ np.linalg.inv(self.T_tool0_tcp)
                    q_goal = nearest_ik(self.model, T_goal, self.q_cmd)
                    motion = JointMove(self.q_cmd, q_goal, v * s, a * s * s)
                else:
                    if cmd == MOVEL:
                        T_goal_tcp = pose_from_vector(target)
                    else:
                        T_goal_tcp = fk(self.model, target) @ self.T_tool0_tcp
                    motion = CartesianMove(
                        self.model, self.T_tool0_tcp, self.q_cmd, T_goal_tcp, v * s, a * s * s
                    )
            except MotionError as exc:
                self._runtime_error(str(exc), q_meas)
                return
            done = self._start(motion, is_async)
        elif cmd == SPEED_STOP:
            decel = st.in_double(0) or DEFAULT_STOP_DECEL
            self._end_motion()
            done = self._start(JointStop(self.q_cmd, self.qd_cmd, decel), False)
        elif cmd in (STOPJ, STOPL):
            decel = st.in_double(0) or DEFAULT_STOP_DECEL
            is_async = st.in_int(1) == 1
            self._end_motion()
            self.servo_target = None
            done = self._start(JointStop(self.q_cmd, self.qd_cmd, decel), is_async)
        elif cmd == SERVO_STOP:
            decel = st.in_double(0) or DEFAULT_STOP_DECEL
            qd = self.qd_servo if self.servo_target is not None else self.qd_cmd
            self.servo_target = None
            self._end_motion()
            done = self._start(JointStop(self.q_cmd, qd, decel), False)
        elif cmd == TEACH_MODE:
            self._end_motion()
            self.servo_target = None
            self.teach = True
        elif cmd == END_TEACH_MODE:
            self.teach = False
            self.hold(q_meas)
        elif cmd == SET_TCP:
            self.tcp_offset = self._args(6).tolist()
            self.T_tool0_tcp = pose_from_vector(self.tcp_offset)
        elif cmd == SET_WATCHDOG:
            # rtde_set_watchdog("input_int_register_0", f, ...): the controller then stops the
            # program when that register is not written at f Hz (kickWatchdog writes it).
            # Unsure: the action ur_rtde passes (stop or pause); emulated as stop.
            self.watchdog_hz = max(0.0, st.in_double(0))
        elif cmd == GET_TCP_OFFSET:
            st.out_double[0:6] = list(self.tcp_offset)
        elif cmd == PROTECTIVE_STOP:
            self._on_protective_stop("triggerProtectiveStop")
            done = False
        elif cmd == STOP_SCRIPT:
            self.stop(q_meas)
            done = False
        elif cmd not in self._unknown:
            self._unknown.add(cmd)
            log.info("command %d is not emulated (answered done)", cmd)
        if done:
            st.out_int[0] = DONE

    def _within_limits(self, q: Array) -> bool:
        if self.q_limits is None:
            return True
        return bool(np.all(q >= self.q_limits[0]) and np.all(q <= self.q_limits[1]))

    def _runtime_error(self, message: str, q_meas: Array) -> None:
        """A URScript runtime error: the program stops where the arm is."""
        log.warning("script runtime error: %s; the program stops", message)
        self.stop(q_meas, "runtime error")

    def _start(self, motion: Any, is_async: bool) -> bool:
        """Run ``motion``: asynchronous (signal_async_operation_started(); the command is
        done now, so True) or blocking (done when the motion ends, so False)."""
        self.motion = motion
        self.motion_async = is_async
        if is_async:
            self._async_write(0)
        else:
            self.blocking = True
        return is_async

    def _end_motion(self) -> None:
        """stop_async_move(): a running async move or stop ends here (signals finished)."""
        if self.motion is not None and self.motion_async:
            self._async_write(-1)
        self.motion = None

    def _async_write(self, value: int) -> None:
        """write_async_progress_register(value): 0 starts an operation, < 0 ends it."""
        self._async_wr = 0 if self._async_wr >= 127 else self._async_wr + 1
        if value == 0:
            self._async_op = 0 if self._async_op >= 127 else self._async_op + 1
        reg = self._async_wr * 65536 + self._async_op * 16777216
        if value >= 0:
            reg += (value & 0x7FFF) + 32768
        self.state.out_int[2] = reg
