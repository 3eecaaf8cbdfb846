"""The emulated UR controller: a real-time control loop over a urctl backend, serving the
RTDE (30004), dashboard (29999), script (30003) and primary (30001) ports on one host.

The loop runs at the model's control rate (500 Hz e-Series, 125 Hz CB3) paced by the wall
clock: period ``k`` ends at ``t0 + k * period``, robot time (RTDE ``timestamp``) is
``k * period``. Each period it reads the command registers (:mod:`.script`), streams the
commanded joints to the backend (``robot.servo``), computes the RTDE outputs (TCP pose
from the model's forward kinematics, the calibrated model's with ``--calibration``) and
sends every started output recipe that is due. If the loop falls more than 50 ms behind
(the machine was busy), it re-anchors its clock instead of racing to catch up; the count
of such slips is in ``state``.

Run it with ``urctl controller`` (a separate process: ur_rtde holds the GIL in its
constructors, so a client in the same Python process would stall the loop).
"""

from __future__ import annotations

import logging
import os
import sys
import threading
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from urctl.backends.base import Robot
from urctl.backends.ports import DASHBOARD_PORT, RTDE_PORT, SCRIPT_PORT, SECONDARY_PORT
from urctl.calibration.primary import PRIMARY_PORT
from urctl.controller import dashboard
from urctl.controller.faults import Injection, serve_control
from urctl.controller.ports import script_received, serve_primary, serve_script
from urctl.controller.rtde_server import RtdeConnection
from urctl.controller.script import ControlScript
from urctl.controller.state import (
    ROBOT_POWER_OFF,
    SAFETY_NORMAL,
    SAFETY_PROTECTIVE_STOP,
    SAFETY_ROBOT_EMERGENCY_STOP,
    ControllerState,
)
from urctl.controller.stats import ServoStats
from urctl.controller.tcp import TcpServer
from urctl.errors import InvalidInputError, UrctlError
from urctl.kinematics.fk import fk
from urctl.models import URModel
from urctl.se3 import pose_to_vector

Array = NDArray[np.float64]
log = logging.getLogger("urctl.controller")

CONTROL_PORT = 30010
#: Re-anchor the loop clock when it is this far behind (s).
MAX_LAG_S = 0.05
#: The interpreter's thread switch interval while the controller runs (s).
GIL_SWITCH_S = 0.0005
#: A program's acceleration feed-forward is cut to this multiple of the model's planning
#: acceleration limits: a move's last, partial period ends its speed in one step, a jump the
#: arm's own trajectory does not have, and one period's torque from it would jolt the servo.
PROGRAM_FF_ACCEL = 3.0
#: A gap between two periods' starts above this (s) counts as late in ``state``.
LATE_GAP_S = 0.010
#: Joint mode code "running" (RTDE joint_mode, every joint).
JOINT_RUNNING = 253


_OUT_INT_NAMES = [f"output_int_register_{i}" for i in range(48)]
_OUT_DOUBLE_NAMES = [f"output_double_register_{i}" for i in range(48)]


def default_version(model: URModel) -> tuple[int, int, int, int]:
    """A controller version matching the model's series (ur_rtde picks 500/125 Hz by it)."""
    return (5, 12, 0, 1101534) if model.series == "e" else (3, 15, 7, 106331)


def parse_version(text: str) -> tuple[int, int, int, int]:
    """``"5.12.0"`` or ``"5.12.0.1101534"`` -> four integers."""
    parts = text.strip().split(".")
    try:
        nums = [int(p) for p in parts]
    except ValueError:
        raise InvalidInputError(
            f"--version {text!r}: write MAJOR.MINOR.BUGFIX[.BUILD], e.g. 5.12.0"
        ) from None
    if not 3 <= len(nums) <= 4 or any(n < 0 for n in nums):
        raise InvalidInputError(
            f"--version {text!r}: write MAJOR.MINOR.BUGFIX[.BUILD], e.g. 5.12.0"
        )
    if len(nums) == 3:
        nums.append(1101534 if nums[0] >= 5 else 106331)
    return (nums[0], nums[1], nums[2], nums[3])


class Controller:
    """The emulator: state, control loop and servers for one host address.

    Args:
        robot: the backend moving the arm (``SimRobot`` or ``KinematicRobot``), built with
            ``control_rate_hz=model.control_rate_hz``.
        model: the model the controller computes poses with (calibrated with
            ``--calibration``); also the one served on the primary interface.
        host: the address to bind (any of 127.0.0.0/8 for local tests).
        version: controller version (ur_rtde reads it; major 5 is e-Series).
        injections: faults due at robot times after the first script start.
        unlock_delay: seconds after a protective stop before the dashboard unlocks it.
        control_port: the fault/control line port (0: none).
        realtime: run the control loop thread with real-time priority (SCHED_FIFO 10, needs
            the privilege; a warning if refused). Off by default: on a shared machine it
            takes CPU from everyone else.
    """

    def __init__(
        self,
        robot: Robot,
        model: URModel,
        host: str = "127.0.0.1",
        version: tuple[int, int, int, int] | None = None,
        injections: list[Injection] | None = None,
        unlock_delay: float = 5.0,
        control_port: int = CONTROL_PORT,
        realtime: bool = False,
    ) -> None:
        self.robot = robot
        self.realtime = realtime
        self.model = model
        self.host = host
        self.period = float(robot.control_period)
        self.rate_hz = 1.0 / self.period
        self.state = ControllerState(version=version or default_version(model))
        # "get robot model" answers the arm's family ("UR5" for a UR5 and a UR5e)
        base_name = model.name.split("-")[0].upper()
        self.state.robot_model_name = (
            base_name.removesuffix("E") if model.series == "e" else base_name
        )
        self.unlock_delay = float(unlock_delay)
        self.injections = sorted(injections or [], key=lambda i: i.at_s)
        self.control_port = control_port
        self.script = ControlScript(
            self.state,
            robot.q(),
            model.qd_max,
            self.period,
            self._script_protective_stop,
            (model.q_min, model.q_max),
            model,
        )
        #: Why the control loop ended, if it failed (the command line reports it).
        self.error: str | None = None
        self.servo = ServoStats()
        self.k = 0
        self.slips = 0
        #: The longest wall-clock gap between two control periods' starts (s), and how many
        #: gaps exceeded LATE_GAP_S (the machine or another thread held the loop up).
        self.max_gap_s = 0.0
        self.late_gaps = 0
        self._refuse_rtde_until = 0.0
        #: programs the RTDE watchdog stopped (setWatchdog, then no write in time)
        self.watchdog_stops = 0
        self._in_tick = False
        self._command_written_k = 0  # the control period of the last command-register write
        self._qd_program = np.zeros(6)  # a program's commanded joint speeds one period ago
        #: For each fault kind, the RTDE timestamp (s) of the first output packet that shows
        #: it (the period it fired in, for --inject; the next period for the control port).
        self.fault_times: dict[str, float] = {}
        self.first_script_time: float | None = None
        self._stop = threading.Event()
        self._rtde: list[RtdeConnection] = []
        self._servers: list[TcpServer] = []
        self._loop_thread: threading.Thread | None = None
        self._prev_pose: Array | None = None
        self._exec_time = 0.0

    # ------------------------------------------------------------------ lifecycle
    @property
    def robot_time(self) -> float:
        return self.k * self.period

    def ports(self) -> dict[str, int]:
        ports = {
            "rtde": RTDE_PORT,
            "dashboard": DASHBOARD_PORT,
            "script": SCRIPT_PORT,
            "secondary": SECONDARY_PORT,
            "primary": PRIMARY_PORT,
        }
        if self.control_port:
            ports["control"] = self.control_port
        return ports

    def start(self) -> None:
        """Bind every port and start the loop (raises ``OSError`` if a port is taken)."""
        # Hand the GIL over every 0.5 ms instead of 5 ms: the client threads' packet
        # handling then delays a control period by well under one period.
        sys.setswitchinterval(GIL_SWITCH_S)
        # warm up: the first forward kinematics may compile or load numba kernels (~1 s),
        # which must not happen inside the first control period
        self._outputs(self.robot.q())
        self._prev_pose = None
        specs = [
            ("rtde", RTDE_PORT, self._serve_rtde, self._refusing_rtde),
            ("dashboard", DASHBOARD_PORT, lambda s: dashboard.serve(s, self), self._refusing),
            ("script", SCRIPT_PORT, self._serve_script, self._refusing),
            ("secondary", SECONDARY_PORT, self._serve_script, self._refusing),
            ("primary", PRIMARY_PORT, self._serve_primary, self._refusing),
        ]
        if self.control_port:
            specs.append(
                ("control", self.control_port, lambda s: serve_control(s, self), lambda: False)
            )
        try:
            for name, port, handler, ref in specs:
                self._servers.append(TcpServer(name, self.host, port, handler, ref))
        except OSError:
            for s in self._servers:
                s.close()
            raise
        for s in self._servers:
            s.start()
        self._loop_thread = threading.Thread(target=self._loop, name="control-loop", daemon=True)
        self._loop_thread.start()

    def request_stop(self) -> None:
        self._stop.set()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until :meth:`request_stop` (or ``timeout``); whether it was requested."""
        return self._stop.wait(timeout)

    def close(self) -> None:
        self._stop.set()
        if self._loop_thread is not None:
            self._loop_thread.join(timeout=2.0)
        for s in self._servers:
            s.close()
        self.robot.close()

    def _refusing(self) -> bool:
        return time.monotonic() < self.state.refuse_until

    def _refusing_rtde(self) -> bool:
        return time.monotonic() < max(self.state.refuse_until, self._refuse_rtde_until)

    # ------------------------------------------------------------------ the loop
    def _loop(self) -> None:
        if self.realtime:
            _try_realtime_priority()
        t0 = time.perf_counter()
        k0 = 0
        last = t0
        while not self._stop.is_set():
            start = time.perf_counter()
            gap = start - last
            last = start
            if gap > self.max_gap_s:
                self.max_gap_s = gap
            if gap > LATE_GAP_S:
                self.late_gaps += 1
            try:
                with self.state.lock:
                    self._tick()
            except UrctlError as exc:  # the backend refused a step: a protective stop
                log.warning("the arm refused a step (%s): protective stop", exc)
                self.fault("protective_stop")
                self.k += 1
            except Exception as exc:  # a bug: stop serving rather than freeze
                log.debug("control loop failed", exc_info=True)
                self.error = f"control loop failed: {type(exc).__name__}: {exc}"
                self._stop.set()
                return
            self._exec_time = time.perf_counter() - start
            deadline = t0 + (self.k - k0) * self.period
            now = time.perf_counter()
            if now < deadline:
                time.sleep(deadline - now)
            elif now - deadline > MAX_LAG_S:
                self.slips += 1
                t0, k0 = now, self.k

    def _tick(self) -> None:
        robot = self.robot
        q_meas = robot.q()
        self.script.tick(q_meas)
        q_cmd = np.clip(self.script.q_cmd, self.model.q_min, self.model.q_max)
        servo_ff = getattr(robot, "servo_ff", None)
        if servo_ff is not None and self.script.program is not None and self.state.program_running:
            # a URScript program's own trajectory: its velocity and acceleration are known (as
            # UR's joint servo, with its dynamic model, knows them), so the sim's servo gets
            # them as feed-forward, as a streamed path's (control/loop.py): the commanded step's
            # mean speed, extrapolated to the period's end, and the change of that speed
            qd = self.script.qd_cmd
            acc = np.clip(
                (qd - self._qd_program) / self.period,
                -PROGRAM_FF_ACCEL * self.model.qdd_max,
                PROGRAM_FF_ACCEL * self.model.qdd_max,
            )
            self._qd_program = qd.copy()
            servo_ff(q_cmd, qd + 0.5 * self.period * acc, acc)
        else:
            self._qd_program = np.zeros(6)
            robot.servo(q_cmd)
        self.k += 1
        wd = self.script.watchdog_hz
        if wd > 0 and self.state.program_running:
            # counted in robot time (control periods since the last write): a real
            # controller reads every packet at once, this process only when it gets the CPU,
            # so a stall of the emulator itself must not look like a silent client
            if (self.k - self._command_written_k) * self.period > 1.0 / wd:
                log.warning("RTDE watchdog: no command-register write for 1/%g s", wd)
                self.watchdog_stops += 1
                self.stop_program("RTDE watchdog")
        self._in_tick = True
        try:
            self._fire_injections()
        finally:
            self._in_tick = False
        values = self._outputs(q_cmd)
        for conn in list(self._rtde):
            conn.publish(self.k, values)

    def _outputs(self, q_cmd: Array) -> dict[str, Any]:
        st = self.state
        q = self.robot.q()
        T_tcp = self.script.T_tool0_tcp
        pose = pose_to_vector(fk(self.model, q) @ T_tcp)
        # the commanded TCP pose only when a client asked for it (a rotation log per period)
        wanted = any("target_TCP_pose" in r.names for c in self._rtde for r in c.outputs)
        target_pose = pose_to_vector(fk(self.model, q_cmd) @ T_tcp) if wanted else pose
        # linear TCP speed by finite difference; the angular part is not computed (zero)
        speed = np.zeros(6)
        if self._prev_pose is not None:
            speed[:3] = (pose[:3] - self._prev_pose[:3]) / self.period
        self._prev_pose = pose
        slider = st.speed_slider
        values: dict[str, Any] = {
            "timestamp": self.robot_time,
            "actual_q": q.tolist(),
            "actual_qd": self.robot.qd().tolist(),
            "target_q": q_cmd.tolist(),
            "target_qd": self.script.qd_cmd.tolist(),
            "actual_TCP_pose": pose.tolist(),
            "target_TCP_pose": target_pose.tolist(),
            "actual_TCP_speed": speed.tolist(),
            "target_TCP_speed": speed.tolist(),
            "robot_mode": st.robot_mode,
            "safety_mode": st.safety_mode,
            "safety_status": st.safety_mode,
            "robot_status_bits": st.robot_status_bits,
            "safety_status_bits": st.safety_status_bits,
            "runtime_state": st.runtime_state,
            "speed_scaling": slider,
            "target_speed_fraction": slider,
            "actual_digital_output_bits": st.digital_out,
            "joint_mode": [JOINT_RUNNING] * 6,
            "joint_temperatures": [30.0] * 6,
            "actual_main_voltage": 48.0,
            "actual_robot_voltage": 48.0 if st.robot_mode != ROBOT_POWER_OFF else 0.0,
            "actual_execution_time": self._exec_time,
            "actual_tool_accelerometer": [0.0, 0.0, 9.81],
            "tcp_offset": self.script.tcp_offset,
        }
        values.update(zip(_OUT_INT_NAMES, st.out_int, strict=True))
        values.update(zip(_OUT_DOUBLE_NAMES, st.out_double, strict=True))
        return values

    # ------------------------------------------------------------------ faults
    def _fire_injections(self) -> None:
        if self.first_script_time is None:
            return
        while (
            self.injections and self.robot_time >= self.first_script_time + self.injections[0].at_s
        ):
            inj = self.injections.pop(0)
            log.warning("injected fault %s at robot time %.3f s", inj.kind, self.robot_time)
            self.fault(inj.kind, inj.arg)

    def fault(self, kind: str, arg: float | None = None) -> None:
        """Raise a controller-level fault now (see :mod:`urctl.controller.faults`)."""
        st = self.state
        with st.lock:
            q = self.robot.q()
            if kind == "protective_stop":
                st.safety_mode = SAFETY_PROTECTIVE_STOP
                st.protective_stop_time = self.robot_time
                self.stop_program("protective stop")
            elif kind == "emergency_stop":
                st.safety_mode = SAFETY_ROBOT_EMERGENCY_STOP
                st.robot_mode = ROBOT_POWER_OFF
                self.stop_program("emergency stop")
            elif kind == "program_stopped":
                self.stop_program("stopped from the pendant")
            elif kind == "remote_control_off":
                st.remote_control = False
                self.stop_program("switched to Local control")
            elif kind == "speed_slider":
                st.speed_slider = 0.5 if arg is None else float(arg)
            elif kind == "connection_drop":
                st.refuse_until = time.monotonic() + (arg or 0.0)
            elif kind == "rtde_drop":
                self._refuse_rtde_until = time.monotonic() + (arg or 0.0)
            else:
                raise InvalidInputError(f"unknown fault {kind!r}")
            self.fault_times[kind] = self.robot_time + (0.0 if self._in_tick else self.period)
            if kind in ("protective_stop", "emergency_stop"):
                self.script.hold(q)
        if kind in ("connection_drop", "rtde_drop"):
            # free the cut connections' input variables now, so a client reconnecting at
            # once is not told IN_USE by its own dead connection
            for conn in list(self._rtde):
                conn.release()
            for s in self._servers:
                if s.name != "control" and (kind == "connection_drop" or s.name == "rtde"):
                    s.drop_clients()
            # stamped again once the sockets are closed: the sender threads may have sent
            # packets of later periods meanwhile (ms under load); the first packet that
            # never arrives is the next one (this period's, inside a tick)
            with st.lock:
                self.fault_times[kind] = self.robot_time + (0.0 if self._in_tick else self.period)

    def clear(self, kind: str) -> None:
        """Undo a fault the pendant would undo (button released, mode switched back)."""
        st = self.state
        with st.lock:
            if kind == "emergency_stop":
                if st.safety_mode == SAFETY_ROBOT_EMERGENCY_STOP:
                    st.safety_mode = SAFETY_NORMAL  # robot stays POWER_OFF until power on
            elif kind == "remote_control_off":
                st.remote_control = True
            elif kind == "speed_slider":
                st.speed_slider = 1.0
            elif kind == "protective_stop":
                if st.safety_mode == SAFETY_PROTECTIVE_STOP:
                    st.safety_mode = SAFETY_NORMAL
            else:
                raise InvalidInputError(
                    f"cannot clear {kind!r}; clear emergency_stop, remote_control_off, "
                    "speed_slider or protective_stop"
                )

    def _script_protective_stop(self, reason: str) -> None:
        self.fault("protective_stop")

    def stop_program(self, reason: str) -> None:
        """Stop the running program (if any); the arm holds where it is."""
        with self.state.lock:
            if self.state.program_running:
                log.info("program stopped: %s", reason)
            # the loop keeps servoing the held joints (the backend's own stop() would step
            # the arm inline, outside the loop's clock)
            self.script.stop(self.robot.q(), reason)

    def reset_stats(self) -> None:
        with self.state.lock:
            self.servo.reset()
            self.max_gap_s = 0.0
            self.late_gaps = 0

    def hand(self, q: list[float]) -> None:
        """Move the arm by hand to ``q`` (rad): only in teach mode (freedrive)."""
        with self.state.lock:
            if not self.script.teach:
                raise InvalidInputError("hand: the robot is not in teach mode (teachMode first)")
            qa = np.clip(np.asarray(q, dtype=np.float64), self.model.q_min, self.model.q_max)
            reset = getattr(self.robot, "reset", None)
            if reset is not None:
                reset(qa)
            self.script.hold(qa)

    # ------------------------------------------------------------------ servers
    def _serve_rtde(self, sock: Any) -> None:
        conn = RtdeConnection(sock, self)
        with self.state.lock:
            self._rtde.append(conn)
        conn.serve()

    def rtde_closed(self, conn: RtdeConnection) -> None:
        conn.release()
        with self.state.lock:
            if conn in self._rtde:
                self._rtde.remove(conn)

    def rtde_inputs(
        self, names: list[str], values: list[Any], t_arrival: float, fresh: bool = True
    ) -> None:
        """Input registers written by a client; ``t_arrival`` is when the packet was read
        and ``fresh`` whether it was read promptly (see :class:`.stats.ServoStats`)."""
        with self.state.lock:
            self.state.write_inputs(names, values)
            if "input_int_register_0" in names:
                self._command_written_k = self.k
            if names and names[0] == "input_int_register_0" and values[0] == 11:
                self.servo.add(t_arrival, fresh)
                self.state.servo_latest = np.asarray(values[1:7], dtype=np.float64)

    def _serve_script(self, sock: Any) -> None:
        serve_script(sock, self)

    def script_received(self, text: str) -> None:
        """A program arrived on the script port (see :func:`.ports.script_received`)."""
        script_received(self, text)

    def _serve_primary(self, sock: Any) -> None:
        serve_primary(sock, self)

    # ------------------------------------------------------------------ inspection
    def snapshot(self) -> dict[str, Any]:
        st = self.state
        with st.lock:
            return {
                "time_s": self.robot_time,
                "q": self.robot.q().tolist(),
                "tcp_pose": self._prev_pose.tolist() if self._prev_pose is not None else None,
                "robot_mode": st.robot_mode,
                "safety_mode": st.safety_mode,
                "program_running": st.program_running,
                "remote_control": st.remote_control,
                "speed_slider": st.speed_slider,
                "digital_out": st.digital_out,
                "teach": self.script.teach,
                "watchdog_hz": self.script.watchdog_hz,
                "watchdog_stops": self.watchdog_stops,
                "program_stops": dict(st.program_stops),
                "scripts_uploaded": st.script_uploaded,
                "loop_slips": self.slips,
                "loop_max_gap_s": self.max_gap_s,
                "loop_late_gaps": self.late_gaps,
                "rtde_clients": len(self._rtde),
                "faults": dict(self.fault_times),
                "rtde_packets_dropped": sum(c.dropped for c in self._rtde),
                "control_rate_hz": self.rate_hz,
                "servo": self.servo.summary(),
            }


def _try_realtime_priority() -> None:
    """SCHED_FIFO for the calling thread (Linux), like ur_rtde's ``rt_priority``."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))  # type: ignore[attr-defined]
    except (AttributeError, OSError) as exc:
        log.warning("real-time priority refused (%s); running at normal priority", exc)
