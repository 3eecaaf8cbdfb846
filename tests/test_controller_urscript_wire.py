"""URScript programs on the emulated controller: in-process through the controller's own
control loop step (no sockets), and end to end over the script ports against
``urctl controller`` (the dashboard's program state, RTDE's runtime state and status bits,
the real ur_rtde's receive interface), with ur_rtde's own control script still working."""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest

from controller_proc import running_controller, wait_until
from urctl.controller import Cell, build_controller, dashboard
from urctl.controller.ports import script_received
from urctl.controller.state import RUNTIME_PLAYING, RUNTIME_STOPPED, STATUS_PROGRAM_RUNNING

pytestmark = pytest.mark.xdist_group("ur_rtde")

Q1 = [0.4, -1.4, 1.4, -1.5708, -1.5708, 0.0]
#: The kinematic backend tracks the command exactly; 1e-9 rad is rounding.
Q_TOL = 1e-9


def ticks(ctl, n: int) -> None:
    for _ in range(n):
        with ctl.state.lock:
            ctl._tick()


def test_program_runs_in_the_control_loop_and_shows_its_state() -> None:
    ctl = build_controller(Cell("ur5e", "kinematic"))
    try:
        with ctl.state.lock:
            script_received(
                ctl,
                "def pick():\n  set_standard_digital_out(1, True)\n"
                f'  movej({Q1}, a=1.4, v=1.05)\n  textmsg("done")\nend\n',
            )
        ticks(ctl, 5)
        assert dashboard.answer(ctl, "programState") == "PLAYING pick"
        assert dashboard.answer(ctl, "running") == "Program running: true"
        out = ctl._outputs(ctl.robot.q())
        assert out["runtime_state"] == RUNTIME_PLAYING
        assert out["robot_status_bits"] & STATUS_PROGRAM_RUNNING
        assert out["actual_digital_output_bits"] & 0b10
        ticks(ctl, 1500)
        assert dashboard.answer(ctl, "programState").startswith("STOPPED")
        out = ctl._outputs(ctl.robot.q())
        assert out["runtime_state"] == RUNTIME_STOPPED
        assert not out["robot_status_bits"] & STATUS_PROGRAM_RUNNING
        np.testing.assert_allclose(ctl.robot.q(), Q1, atol=Q_TOL)
        assert ctl.script.program.messages == [("textmsg", "done")]
    finally:
        ctl.close()


def test_dashboard_stop_and_protective_stop_end_a_program() -> None:
    ctl = build_controller(Cell("ur5e", "kinematic"))
    try:
        with ctl.state.lock:
            script_received(ctl, f"def slow():\n  movej({Q1}, a=0.5, v=0.2)\nend\n")
        ticks(ctl, 100)
        assert dashboard.answer(ctl, "stop") == "Stopped"
        q_stop = ctl.robot.q().copy()
        ticks(ctl, 50)
        np.testing.assert_allclose(ctl.robot.q(), q_stop, atol=Q_TOL)
        assert dashboard.answer(ctl, "programState").startswith("STOPPED")
        with ctl.state.lock:
            script_received(ctl, f"def again():\n  movej({Q1}, a=0.5, v=0.2)\nend\n")
        ticks(ctl, 10)
        ctl.fault("protective_stop")
        ticks(ctl, 10)
        assert not ctl.state.program_running
    finally:
        ctl.close()


def test_compile_error_does_not_start_and_secondary_program_runs_beside() -> None:
    ctl = build_controller(Cell("ur5e", "kinematic"))
    try:
        with ctl.state.lock:
            script_received(ctl, "def bad():\n  x = (1 + \nend\n")
        assert not ctl.state.program_running
        assert ctl.script.compile_error is not None and ctl.script.compile_error.line == 3
        with ctl.state.lock:
            script_received(ctl, f"def main():\n  movej({Q1}, a=0.5, v=0.2)\nend\n")
            script_received(ctl, "sec io():\n  set_tool_digital_out(0, True)\nend\n")
        ticks(ctl, 10)
        assert ctl.state.program_running and ctl.state.program_name == "main"
        assert ctl.state.digital_out & (1 << 16)
        with ctl.state.lock:
            script_received(ctl, "sec mv():\n  sleep(1)\nend\n")
        assert ctl.state.program_running  # the primary program goes on
    finally:
        ctl.close()


def _send(host: str, port: int, text: str) -> None:
    with socket.create_connection((host, port), timeout=5.0) as s:
        s.sendall(text.encode())
        time.sleep(0.2)


@pytest.mark.slow
def test_script_ports_run_urscript_end_to_end() -> None:
    import rtde_receive

    with running_controller(backend="kinematic") as ctl:
        program = (
            "def demo():\n"
            "  home = get_actual_joint_positions()\n"
            f"  movej({Q1}, a=1.4, v=1.05, r=0.05)\n"
            "  x = get_actual_tcp_pose()\n"
            "  movel(pose_trans(x, p[0, 0, 0.05, 0, 0, 0]), a=1.2, v=0.25)\n"
            "  set_tool_digital_out(0, True)\n"
            "  sleep(0.3)\n"
            "  movej(home)\n"
            "end\n"
        )
        _send(ctl.host, 30002, program)
        assert wait_until(lambda: ctl.dashboard("programState") == "PLAYING demo", 5.0)
        r = rtde_receive.RTDEReceiveInterface(ctl.host)
        try:
            assert r.getRuntimeState() == RUNTIME_PLAYING
            assert r.getRobotStatus() & STATUS_PROGRAM_RUNNING
            assert wait_until(lambda: ctl.dashboard("programState").startswith("STOPPED"), 20.0)
            assert r.getDigitalOutState(16)
            q = np.array(r.getActualQ())
        finally:
            r.disconnect()
        np.testing.assert_allclose(q, ctl.state()["q"], atol=1e-6)
        # a runtime error on 30003: the program stops and the log names the line
        _send(ctl.host, 30003, 'def oops():\n  textmsg("a")\n  movec(1, 2)\nend\n')
        assert wait_until(
            lambda: any("Runtime error on line 3" in ln for ln in ctl.stderr_lines), 5.0
        )
        assert ctl.dashboard("running") == "Program running: false"


@pytest.mark.slow
def test_ur_rtde_control_script_still_runs_beside_urscript() -> None:
    import rtde_control

    with running_controller(backend="kinematic") as ctl:
        _send(ctl.host, 30003, "def first():\n  sleep(0.2)\nend\n")
        c = rtde_control.RTDEControlInterface(ctl.host)
        try:
            assert c.moveJ(Q1, 1.0, 1.4)
            assert ctl.dashboard("programState") == "PLAYING rtde_control"
        finally:
            c.stopScript()
            c.disconnect()
        np.testing.assert_allclose(ctl.state()["q"], Q1, atol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("accel_ff", [True, False])
def test_program_moves_are_tracked_with_acceleration_feed_forward(monkeypatch, accel_ff) -> None:
    """A program's own acceleration reaches the simulated servo (as UR's controller knows its
    trajectory and the arm's dynamics): blended movep corners, where the path turns fastest,
    are tracked within 1 mrad on every joint (measured 0.38 mrad). With the velocity alone
    (``accel_ff`` false: the acceleration term cut to 0) they lag by 2.1 mrad, what took the
    pen 0.61 mm from the exported camera drawing's strokes (0.40 mm with it)."""
    pytest.importorskip("mujoco")
    from urctl.controller import core

    if not accel_ff:
        monkeypatch.setattr(core, "PROGRAM_FF_ACCEL", 0.0)
    ctl = build_controller(Cell("ur5e", "sim"))
    try:
        with ctl.state.lock:
            script_received(
                ctl,
                "def corners():\n  x = get_actual_tcp_pose()\n"
                "  movep(pose_trans(x, p[0.05, 0, 0, 0, 0, 0]), a=2.5, v=0.3, r=0.01)\n"
                "  movep(pose_trans(x, p[0.05, 0.05, 0, 0, 0, 0]), a=2.5, v=0.3, r=0.01)\n"
                "  movep(pose_trans(x, p[0, 0.05, 0, 0, 0, 0]), a=2.5, v=0.3, r=0.01)\n"
                "  movel(x, a=2.5, v=0.3)\nend\n",
            )
        ticks(ctl, 5)
        assert dashboard.answer(ctl, "programState") == "PLAYING corners"
        ticks(ctl, 1000)
        assert dashboard.answer(ctl, "programState").startswith("STOPPED")
        log = ctl.robot.tracking_log()
        lag = float(np.max(np.abs(log.q_cmd - log.q)))
    finally:
        ctl.close()
    # 1 mrad: 2.6x the lag measured with both feed-forwards, half of it with velocity alone
    assert (lag < 1e-3) == accel_ff, lag
