"""The RTDE backend (``RtdeRobot``) against an in-process stand-in for ur_rtde.

No physical UR robot and no URSim are attached to this machine: ``tests/rtde_standin.py``
mirrors ur_rtde 1.6's classes and call signatures (checked against the installed ur_rtde
below when it is importable), integrates joint motion ideally and injects faults. The runs
go through the real :class:`urctl.control.Controller` and the CLI (``urctl.cli.main.main``)
in-process; only the connection-failure test uses the real ur_rtde, as a subprocess.
"""

from __future__ import annotations

import json
import math
import socket
import struct
import subprocess
import sys
import threading
import time
from dataclasses import replace

import numpy as np
import pytest

from rtde_standin import StandinController
from urctl.backends import make_backend
from urctl.backends import rtde as rtde_mod
from urctl.backends.base import GRIPPER, Robot, SupportsNativeJointMoves
from urctl.backends.rtde import RtdeLink, RtdeRobot, probe_controller
from urctl.backends.rtde import robot as rtde_robot
from urctl.cli.main import main
from urctl.control import Controller, ControllerConfig, ControlParams
from urctl.errors import (
    BackendError,
    InvalidInputError,
    JointLimitError,
    RobotFaultError,
    SafetyError,
)
from urctl.kinematics.fk import fk
from urctl.models import model

UR5E = model("ur5e")
UR5 = model("ur5")
#: The default link settings (each test's stand-in interfaces go in).
LINK = RtdeLink()
#: Relative slack the backend allows on streamed steps (encoder noise at stream start).
SLACK = rtde_mod.SPEED_CHECK_SLACK


def connect(m=UR5E, series="e", link=LINK, **kw):
    sc = StandinController(model=m.name, series=series)
    faults = kw.pop("inject", [])
    for f in faults:
        sc.inject(*f[:1], **f[1])
    r = RtdeRobot(m, "10.0.0.7", link=replace(link, interfaces=sc.interfaces()), **kw)
    return sc, r


def goal_from(r, dx=0.0, dy=0.0, dz=0.0):
    """A TCP goal offset from the current tool0 pose (base frame, metres)."""
    T = fk(r.model, r.q())
    T[:3, 3] += (dx, dy, dz)
    return T


def servo_calls(sc):
    return [c for c in sc.log if c.name == "servoJ"]


# --------------------------------------------------------------------------- API mirror
USED = {
    "rtde_control": (
        "RTDEControlInterface",
        [
            "servoJ",
            "servoStop",
            "moveJ",
            "stopJ",
            "stopScript",
            "initPeriod",
            "waitPeriod",
            "setTcp",
            "teachMode",
            "endTeachMode",
            "isConnected",
            "disconnect",
            "reconnect",
            "isProgramRunning",
            "getStepTime",
            "getAsyncOperationProgress",
            "getAsyncOperationProgressEx",
        ],
    ),
    "rtde_receive": (
        "RTDEReceiveInterface",
        [
            "getActualQ",
            "getActualQd",
            "getActualTCPPose",
            "getTimestamp",
            "getRobotMode",
            "getSafetyMode",
            "isProtectiveStopped",
            "isEmergencyStopped",
            "isConnected",
            "disconnect",
            "reconnect",
        ],
    ),
    "rtde_io": ("RTDEIOInterface", ["setStandardDigitalOut", "isConnected", "disconnect"]),
}


@pytest.mark.parametrize("module", sorted(USED))
def test_standin_mirrors_the_installed_ur_rtde_names(module):
    real_mod = pytest.importorskip(module)
    cls_name, methods = USED[module]
    real = getattr(real_mod, cls_name)
    fake = {"rtde_control": 0, "rtde_receive": 1, "rtde_io": 2}[module]
    fake_cls = StandinController().interfaces()[fake]
    for name in methods:
        assert hasattr(real, name), f"ur_rtde {cls_name} has no {name}"
        assert hasattr(fake_cls, name), f"stand-in {cls_name} lacks {name}"
    assert fake_cls.__name__ == cls_name


# --------------------------------------------------------------------------- rate, schemes
@pytest.mark.parametrize(("m", "series", "rate"), [(UR5E, "e", 500.0), (UR5, "cb3", 125.0)])
def test_servo_rate_is_the_controllers(m, series, rate):
    sc, r = connect(m, series)
    assert r.control_period == pytest.approx(1.0 / rate, abs=1e-15)
    ctl = Controller(r, "rr", ControlParams(speed_fraction=0.25))
    res = ctl.move_to(goal_from(r, dx=0.05))
    assert res.converged
    calls = servo_calls(sc)
    assert len(calls) == res.steps
    # servoJ's `time` argument is the period; commands go out exactly one period apart
    # (virtual clock of the stand-in; 1e-9 s covers float accumulation over ~1000 steps).
    assert all(c.args[3] == pytest.approx(1.0 / rate, abs=1e-15) for c in calls)
    dt = np.diff([c.t for c in calls])
    assert np.allclose(dt, 1.0 / rate, atol=1e-9)
    # Robot time counts the streamed periods.
    assert r.time == pytest.approx(res.steps / rate, abs=1e-12)
    r.close()


def test_series_mismatch_is_refused():
    with pytest.raises(BackendError, match="CB3 arm"):
        connect(UR5, "e")  # a UR5 (CB3) model on an e-Series controller


def test_ik_is_servo_stop_then_movej_capped_at_the_speed_fraction():
    sc, r = connect()
    ctl = Controller(r, "ik", ControlParams(speed_fraction=0.25))
    # 3 cm: short enough that the planned joint move stays under the speed limit; see
    # test_long_ik_move_through_the_controller for the longer case.
    res = ctl.move_to(goal_from(r, dy=0.03))
    assert res.converged and res.position_error_m <= 1e-4
    assert sc.commands() == ["setTcp", "servoStop", "moveJ"]
    mv = sc.log[-1]
    _, speed, accel, asynchronous = mv.args
    assert asynchronous is True  # polled once per period, so faults and Ctrl-C stop it
    assert speed <= 0.25 * float(np.min(UR5E.qd_max)) + 1e-12
    assert accel <= float(np.min(UR5E.qdd_max)) + 1e-12
    # moveJ time is measured on the robot's clock (stand-in trapezoid; one period slack).
    ev = [e for e in r.events() if e.kind == "move_joints"][-1]
    assert r.time == pytest.approx(ev.data["duration_s"], abs=r.control_period)
    assert sc.violations == []


def test_long_ik_move_through_the_controller():
    _, r = connect()
    ctl = Controller(r, "ik", ControlParams(speed_fraction=0.25))
    assert ctl.move_to(goal_from(r, dx=0.1, dy=0.1)).converged


@pytest.mark.parametrize("scheme", ["rr", "tj", "dls", "straight"])
def test_streaming_schemes_send_only_servoj(scheme):
    sc, r = connect(link=RtdeLink(lookahead_time=0.05, gain=500))
    method = "dls" if scheme == "straight" else scheme
    ctl = Controller(r, method, ControlParams(speed_fraction=0.25, cart_speed=0.1))
    res = ctl.move_to(goal_from(r, dx=0.04, dz=-0.02), straight=scheme == "straight")
    assert res.converged
    motion = sc.commands({"servoJ", "moveJ", "servoStop", "stopJ"})
    assert set(motion) == {"servoJ"} and len(motion) == res.steps
    for c in servo_calls(sc):
        _, speed, accel, t, lookahead, gain = c.args
        assert (speed, accel) == (0.0, 0.0)  # ur_rtde ignores them
        assert t == r.control_period and lookahead == 0.05 and gain == 500
    assert sc.violations == []
    r.close()
    assert sc.commands()[-2:] == ["servoStop", "stopScript"]


def test_no_commanded_target_breaks_the_limits():
    sc, r = connect()
    ctl = Controller(r, "rr", ControlParams(speed_fraction=0.25))
    for d in ((0.1, 0, 0), (0, 0.15, -0.1), (-0.1, -0.15, 0.1)):
        assert ctl.move_to(goal_from(r, *d)).converged
    Q = np.array([c.args[0] for c in servo_calls(sc)])
    assert np.all(Q >= UR5E.q_min) and np.all(Q <= UR5E.q_max)
    steps = np.abs(np.diff(np.vstack([Q[:1], Q]), axis=0)) / r.control_period
    assert np.all(steps <= 0.25 * UR5E.qd_max * (1 + SLACK))
    assert sc.violations == []


def test_targets_outside_the_limits_are_refused_and_never_sent():
    sc, r = connect()
    n0 = len(sc.log)
    q = r.q()
    bad = q.copy()
    bad[2] = 7.0  # beyond +2 pi
    with pytest.raises(JointLimitError):
        r.servo(bad)
    with pytest.raises(JointLimitError):
        r.move_joints(np.array([q, bad]), 1.0, 1.0)
    with pytest.raises(InvalidInputError):
        r.servo(np.full(6, np.nan))
    fast = q.copy()
    fast[0] += 0.1  # 0.1 rad in 2 ms = 50 rad/s
    with pytest.raises(SafetyError, match="nothing sent"):
        r.servo(fast)
    assert [c.name for c in sc.log[n0:]] == []
    r.close()


def test_servo_stop_before_every_movej():
    sc, r = connect()
    rr = Controller(r, "rr", ControlParams(speed_fraction=0.25))
    ik = Controller(r, "ik", ControlParams(speed_fraction=0.25))
    for ctl, d in ((rr, 0.03), (ik, -0.03), (rr, 0.02), (ik, 0.02)):
        ctl.q_cmd = r.q()  # two controllers share one robot: start from the measured joints
        assert ctl.move_to(goal_from(r, dy=d)).converged
    names = sc.commands()
    assert names.count("moveJ") == 2
    for i, n in enumerate(names):
        if n == "moveJ":
            last_servo = max((k for k in range(i) if names[k] == "servoJ"), default=-1)
            assert "servoStop" in names[last_servo + 1 : i]
    assert sc.violations == []  # the stand-in flags a moveJ during a servo stream


# --------------------------------------------------------------------------- faults
FAULTS = [
    # (injected, kind raised, extra servoJ calls after the fault before it is detected)
    ("protective_stop", "protective_stop", 0),
    ("emergency_stop", "emergency_stop", 0),
    ("disconnect", "disconnect", 0),
    ("program_stopped", "program_stopped", 0),
    ("overrun", "stall", 0),
    ("speed_slider", "stall", 0),
    # Seen only over the detection window of stall_periods (25 at 500 Hz = 50 ms). The
    # stand-in freezes the last timestamp read, which is the one robot time read at the end
    # of the fault's own period, so the stale count starts one period later.
    ("stale", "disconnect", 25),
    ("stall", "stall", 25),
]


@pytest.mark.parametrize(("injected", "kind", "extra"), FAULTS)
def test_fault_mid_stream_stops_within_one_period(injected, kind, extra):
    N = 100  # the fault happens right after the 100th servoJ
    sc, r = connect(inject=[(injected, {"after": "servoJ", "count": N})])
    samples = []
    ctl = Controller(
        r,
        "rr",
        ControlParams(speed_fraction=0.25),
        config=ControllerConfig(observer=lambda t, q, qc, pe, re: samples.append(t)),
    )
    with pytest.raises(RobotFaultError) as err:
        ctl.move_to(goal_from(r, dx=0.1))
    e = err.value
    assert e.kind == kind
    assert r.host in str(e) and "\n" not in str(e)
    n_servo = len(servo_calls(sc))
    if injected == "overrun":
        # the late period is found before the next target is sent
        assert n_servo == N
        assert "fell behind" in str(e)
    else:
        assert n_servo == N + extra
        # detection latency: within one period of the fault for the immediate kinds, and
        # within one period of the end of the detection window for stall/stale
        assert e.time_s - sc.fault_time <= (extra + 1) * r.control_period + 1e-12
    # the log is intact: one observer sample per servo() call up to the fault. The state is
    # checked once per period, at its start: a fault (and the overrun) shown after a servoJ
    # is found by the next call, before its servoJ; a lost link already by the same call's
    # waitPeriod, and the stall/stale windows after the servoJ of the call completing them
    found_next = injected not in ("disconnect", "stall", "stale")
    assert len(samples) == n_servo + found_next
    gaps = np.diff(samples)
    if injected == "overrun":
        # robot time is the controller's clock: the late period shows its real length
        # (virtual clock, exact to rounding)
        assert gaps[-1] == pytest.approx(r.control_period + 0.1, abs=1e-12)
        gaps = gaps[:-1]
    if injected == "stale":
        # no fresh data reaches the client: the controller's clock, as read, stands still
        k = int(np.flatnonzero(gaps == 0.0)[0])
        assert k >= N - 2 and np.all(gaps[k:] == 0.0)
        gaps = gaps[:k]
    assert np.allclose(gaps, r.control_period, atol=1e-12)
    events = r.events()
    assert events[-1].kind == "fault" and events[-1].data["kind"] == kind
    # stopped: servoStop right after the fault (not possible on a lost connection)
    after = [c.name for c in sc.log if c.name != "servoJ"][-1:]
    if kind != "disconnect":
        assert after == ["servoStop"]
    # nothing moves after the fault: later calls re-raise without sending
    n_log = len(sc.log)
    with pytest.raises(RobotFaultError):
        r.servo(r.q())
    with pytest.raises(RobotFaultError):
        r.move_joints(np.array([r.q()]), 1.0, 1.0)
    r.stop()
    assert len(sc.log) == n_log
    r.close()
    assert sc.motion_after_fault() == [] or injected in ("stall", "stale")
    assert sc.violations == []


def test_protective_stop_during_movej_is_caught_in_the_next_poll():
    # the fault comes while moveJ runs, right after the 5th progress poll
    sc, r = connect(
        inject=[("protective_stop", {"after": "getAsyncOperationProgressEx", "count": 5})]
    )
    ctl = Controller(r, "ik", ControlParams(speed_fraction=0.25))
    with pytest.raises(RobotFaultError, match="protective stop") as err:
        ctl.move_to(goal_from(r, dy=0.03))
    assert err.value.kind == "protective_stop"
    assert sc.commands()[-2:] == ["moveJ", "stopJ"]
    assert sc.reads["initPeriod"] == 6  # found at the check of the next poll period
    assert sc.motion_after_fault() == []


def test_a_robot_already_stopped_refuses_to_start():
    sc = StandinController()
    sc.protective = True
    sc.safety_mode = 3
    with pytest.raises(RobotFaultError, match="unlock the protective stop"):
        RtdeRobot(UR5E, "10.0.0.7", link=RtdeLink(interfaces=sc.interfaces()))
    assert sc.commands({"servoJ", "moveJ"}) == []


# --------------------------------------------------------------------------- tool, gripper
def test_set_tool_sends_the_tcp_as_a_ur_pose_vector():
    sc, _ = connect(tool=GRIPPER)
    assert sc.log[0].name == "setTcp"
    # GRIPPER: 0.15 m along tool0 z, no rotation (exact in float64).
    assert sc.log[0].args[0] == [0.0, 0.0, 0.15, 0.0, 0.0, 0.0]


def test_gripper_through_a_digital_output_or_a_logged_noop():
    sc, r = connect(gripper_output=3)
    r.set_gripper(True)
    r.set_gripper(False)
    assert [c.args for c in sc.log if c.name == "setStandardDigitalOut"] == [(3, True), (3, False)]
    assert [e.kind for e in r.events()][-2:] == ["grip", "release"]
    sc2, r2 = connect()
    r2.set_gripper(True)
    assert sc2.commands({"setStandardDigitalOut"}) == []
    assert r2.events()[-1].data["sent"] is False


def test_close_stops_the_script_and_disconnects():
    sc, r = connect()
    r.servo(r.q())
    r.close()
    r.close()  # safe twice
    # disconnect is not a command (the stand-in counts it as a read): once per interface.
    assert sc.commands()[-2:] == ["servoStop", "stopScript"]
    assert sc.reads["disconnect"] == 2  # control and receive (no IO interface opened)
    with pytest.raises(BackendError, match="closed"):
        r.servo(r.q())


def test_bad_options_are_input_errors():
    sc = StandinController()
    for kw in ({"speed_fraction": 0.0}, {"gripper_output": 9}):
        with pytest.raises(InvalidInputError):
            RtdeRobot(UR5E, "10.0.0.7", link=RtdeLink(interfaces=sc.interfaces()), **kw)
    for kw in (
        {"lookahead_time": 0.5},
        {"gain": 50},
        {"frequency": 1000},
        {"connect_timeout_s": 0.0},
        {"max_stream_gap_s": 0.0},
        {"stall_periods": 1},
        {"watchdog_hz": 1000.0},
    ):
        with pytest.raises(InvalidInputError):
            RtdeLink(**kw)  # refused where it is built, before anything connects
    with pytest.raises(InvalidInputError):
        RtdeRobot(UR5E, " ", link=RtdeLink(interfaces=sc.interfaces()))


def test_make_backend_builds_it_and_it_is_a_robot():
    sc = StandinController()
    r = make_backend("rtde", UR5E, host="10.0.0.7", link=RtdeLink(interfaces=sc.interfaces()))
    assert isinstance(r, Robot) and isinstance(r, SupportsNativeJointMoves)
    assert r.info()["control_rate_hz"] == 500.0
    r.close()


# --------------------------------------------------------------------------- connecting
def test_library_errors_become_one_line_backend_errors():
    sc = StandinController(refuse=True)
    with pytest.raises(BackendError, match=r"10\.0\.0\.7") as err:
        RtdeRobot(UR5E, "10.0.0.7", link=RtdeLink(interfaces=sc.interfaces()))
    assert "\n" not in str(err.value)
    sc = StandinController(remote_control=False)
    with pytest.raises(BackendError, match="Remote Control"):
        RtdeRobot(UR5E, "10.0.0.7", link=RtdeLink(interfaces=sc.interfaces()))


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_probe_of_a_closed_port_fails_fast():
    port = _free_port()
    t0 = time.monotonic()
    with pytest.raises(BackendError, match="connection refused") as err:
        probe_controller("127.0.0.1", 2.0, rtde_port=port, dashboard_port=None, script_port=None)
    assert (
        time.monotonic() - t0 < 3.0
    )  # refused at once on loopback (3 s: slack for a loaded CI machine)
    assert f"127.0.0.1:{port}" in str(err.value)


def _server(handler):
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)
    stop = threading.Event()

    def loop():
        srv.settimeout(0.2)
        while not stop.is_set():
            try:
                c, _ = srv.accept()
            except OSError:
                continue
            threading.Thread(target=handler, args=(c, stop), daemon=True).start()

    threading.Thread(target=loop, daemon=True).start()
    return srv, stop


def _silent(conn, stop):
    stop.wait(5.0)
    conn.close()


def _fake_rtde(version):
    def handle(conn, stop):
        with conn:
            conn.settimeout(2.0)
            for _ in range(2):
                size, kind = struct.unpack(">HB", conn.recv(3))
                if size > 3:
                    conn.recv(size - 3)
                if kind == 86:
                    conn.sendall(struct.pack(">HBB", 4, 86, 1))
                elif kind == 118:
                    conn.sendall(struct.pack(">HBIIII", 19, 118, *version))

    return handle


def test_probe_of_a_silent_listener_times_out_with_a_clear_message():
    # ur_rtde itself blocks (holding the GIL) on such a port; the probe must not.
    srv, stop = _server(_silent)
    port = srv.getsockname()[1]
    t0 = time.monotonic()
    try:
        with pytest.raises(BackendError, match="did not answer the RTDE handshake"):
            probe_controller(
                "127.0.0.1", 0.5, rtde_port=port, dashboard_port=None, script_port=None
            )
    finally:
        stop.set()
        srv.close()
    assert time.monotonic() - t0 < 3.0  # the 0.5 s budget plus scheduling slack on a loaded machine


@pytest.mark.parametrize(
    ("version", "series", "rate"), [((5, 12, 0, 1), "e", 500.0), ((3, 15, 7, 0), "cb3", 125.0)]
)
def test_probe_reads_the_controller_version(version, series, rate):
    srv, stop = _server(_fake_rtde(version))
    try:
        info = probe_controller(
            "127.0.0.1", 2.0, rtde_port=srv.getsockname()[1], dashboard_port=None, script_port=None
        )
    finally:
        stop.set()
        srv.close()
    assert info.version == version and info.series == series and info.rate_hz == rate


def _port_open(port):
    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex(("127.0.0.1", port)) == 0


def test_cli_move_without_a_controller_fails_cleanly_within_20_s():
    """The real ur_rtde (if installed) as a subprocess: nothing listens at 127.0.0.1."""
    if _port_open(30004):
        pytest.skip("something listens on 127.0.0.1:30004")
    have = True
    try:
        import rtde_control  # noqa: F401
    except ImportError:
        have = False
    t0 = time.monotonic()
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "urctl.cli.main",
            "move",
            "--backend",
            "rtde",
            "--host",
            "127.0.0.1",
            "--to",
            "-0.4,0.3,0.2,3.14,0,0",
        ],
        capture_output=True,
        text=True,
        timeout=20,
    )
    elapsed = time.monotonic() - t0
    assert elapsed < 20.0
    assert proc.returncode == (3 if have else 2), proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    if have:
        assert "127.0.0.1:30004" in lines[0] and "check the IP address" in lines[0]


# --------------------------------------------------------------------------- the CLI
@pytest.fixture
def standin(monkeypatch):
    """The CLI's ``--backend rtde`` talks to a UR5 (CB3) stand-in through the module hook."""
    sc = StandinController(model="ur5", series="cb3")
    monkeypatch.setattr(rtde_mod, "INTERFACE_FACTORY", sc.interfaces)
    return sc


GOAL = "-0.4,0.3,0.2,3.14,0,0"
# --no-preview: these tests look at the commands streamed to the robot stand-in; the preview
# itself (a simulator run first, then a question) is tested on its own.
MOVE = ["move", "--backend", "rtde", "--host", "10.1.2.3", "--to", GOAL, "--json", "--no-preview"]


def test_cli_move_rr_streams_servoj_at_125_hz(standin, capsys):
    code = main([*MOVE, "--method", "rr", "--speed", "0.25"])
    out, err = capsys.readouterr()
    assert code == 0, err
    rep = json.loads(out)
    assert rep["backend"] == "rtde" and rep["converged"]
    calls = servo_calls(standin)
    assert len(calls) == rep["steps"] and all(c.args[3] == 0.008 for c in calls)
    assert rep["max_joint_speed_ratio"] <= 0.25 + 1e-9
    assert standin.commands()[-2:] == ["servoStop", "stopScript"]


def test_cli_move_protective_stop_exits_3_with_one_line(standin, capsys):
    standin.inject("protective_stop", after="servoJ", count=40)
    code = main([*MOVE, "--method", "dls", "--speed", "0.25"])
    out, err = capsys.readouterr()
    # no report (the move was stopped); under --json the error is the one object on stdout
    assert code == 3 and json.loads(out) == {
        "error": err[len("urctl: error: ") : -1],
        "exit_code": 3,
    }
    assert err.startswith("urctl: error: robot at 10.1.2.3 stopped")
    assert "protective stop" in err and len(err.strip().splitlines()) == 1
    assert len(servo_calls(standin)) == 40 and standin.motion_after_fault() == []


def test_cli_move_on_the_robot_defaults_to_a_quarter_of_the_speed_limits(standin, capsys):
    # Without --speed, the robot backend runs at 0.25 of the joint speed limits (0.5 in sim).
    code = main([*MOVE, "--method", "rr"])
    _, err = capsys.readouterr()
    assert code == 0, err
    Q = np.array([c.args[0] for c in servo_calls(standin)])
    steps = np.abs(np.diff(np.vstack([standin.q0, Q]), axis=0)) / 0.008
    assert np.all(steps <= 0.25 * UR5.qd_max * (1 + SLACK) + rtde_mod.STEP_CHECK_SLACK_RAD / 0.008)


def test_cli_pick_place_reports_a_disconnect(standin, capsys, tmp_path):
    standin.inject("disconnect", after="servoJ", count=60)
    code = main(
        [
            "pick-place",
            "--backend",
            "rtde",
            "--host",
            "10.1.2.3",
            "--method",
            "rr",
            "--no-preview",
            "--speed",
            "0.25",
            "--start",
            "-0.45,0.25,0.02,3.14159,0,0",
            "--target",
            "-0.45,-0.25,0.02,3.14159,0,0",
            "--out",
            str(tmp_path / "run"),
            "--json",
        ]
    )
    out, err = capsys.readouterr()
    assert code == 3, err  # a robot fault: exit 3, one line, the report still printed
    # (stderr may also carry a matplotlib legend warning from reports/plots.py on a short run)
    errors = [line for line in err.splitlines() if line.startswith("urctl:")]
    assert len(errors) == 1 and "connection to the robot was lost" in errors[0]
    assert "Traceback" not in err
    rep = json.loads(out)
    assert rep["fault"]["kind"] == "disconnect" and "connection" in rep["fault"]["message"]
    log = (tmp_path / "run" / "log.jsonl").read_text().splitlines()
    assert any('"fault"' in line for line in log)  # the run log is kept, with the fault
    assert standin.motion_after_fault() == []


def test_robot_time_after_a_fault_matches_the_stand_in_clock():
    sc, r = connect(inject=[("protective_stop", {"after": "servoJ", "count": 25})])
    with pytest.raises(RobotFaultError) as err:
        Controller(r, "rr", ControlParams(speed_fraction=0.25)).move_to(goal_from(r, dx=0.05))
    # The fault shows right after the 25th target (24 completed periods of 2 ms); the state
    # is checked once per period, at its start, so the next period's check finds it: one
    # period later, before the 26th target goes out.
    assert err.value.time_s == pytest.approx(25 * 0.002, abs=1e-12)
    assert math.isclose(sc.fault_time, 24 * 0.002, abs_tol=1e-12)


def test_missing_ur_rtde_is_an_optional_dependency_error(monkeypatch):
    from urctl.errors import OptionalDependencyError

    monkeypatch.setitem(sys.modules, "rtde_control", None)  # makes the import fail
    monkeypatch.setattr(rtde_mod, "INTERFACE_FACTORY", None)
    with pytest.raises(OptionalDependencyError, match=r"urctl\[robot\]"):
        RtdeRobot(UR5E, "10.0.0.7")


def test_set_interface_factory_routes_new_robots_to_the_stand_in():
    sc = StandinController()
    rtde_mod.set_interface_factory(sc.interfaces)
    try:
        r = RtdeRobot(UR5E, "10.0.0.7")  # no probe: the hook's interfaces are used as they are
    finally:
        rtde_mod.set_interface_factory(None)
    assert sc.commands() == ["setTcp"] and rtde_mod.INTERFACE_FACTORY is None
    r.close()


# ------------------------------------------------- exceptions raised by ur_rtde itself
#: The exception types ur_rtde's pybind11 bindings raise (RuntimeError for std::runtime_error,
#: std::logic_error and boost/std::system_error; ValueError for std::range_error and
#: std::invalid_argument, e.g. "The value is not within [0.03;0.2]"; TypeError for arguments
#: pybind11 cannot convert) and the OSError family of a dropped socket.
UR_RTDE_EXCEPTIONS = [
    RuntimeError("RTDE control script is not running!"),
    ValueError("The value is not within [0.03;0.2]"),
    TypeError("servoJ(): incompatible function arguments"),
    ConnectionResetError(104, "Connection reset by peer"),
    TimeoutError("timed out"),
    OSError(113, "No route to host"),
]
_EXC_IDS = [type(e).__name__ for e in UR_RTDE_EXCEPTIONS]
#: Calls made while streaming (servo) and during a joint move (move_joints). getTimestamp is
#: read best-effort (an exception there only skips that period's staleness check).
STREAM_CALLS = ["initPeriod", "servoJ", "waitPeriod", "getActualQ", "isConnected", "getSafetyMode"]
MOVEJ_CALLS = ["servoStop", "moveJ", "getAsyncOperationProgressEx", "getActualQd"]


def _assert_stopped_cleanly(sc, r, err, at):
    """One-line urctl error naming the host; no motion command after the exception; the
    arm stopped (servoStop/stopJ) unless the link is gone; a fault refuses further motion."""
    e = err.value
    assert isinstance(e, BackendError)
    assert r.host in str(e) and "\n" not in str(e)
    after = [c.name for c in sc.log[at:]]
    assert not set(after) & {"servoJ", "moveJ", "speedJ", "moveL", "servoL"}, after
    lost = isinstance(e, RobotFaultError) and e.kind == "disconnect"
    if not lost:
        assert set(after) & {"servoStop", "stopJ"} or r._mode.value == "idle", after
    if isinstance(e, RobotFaultError):
        assert r.fault is e and r.events()[-1].kind == "fault"
        n = len(sc.log)
        with pytest.raises(RobotFaultError):
            r.servo(r.q())
        assert len(sc.log) == n
    assert sc.violations == []


def _raise_later(sc, call, exc, k=4):
    """Make the k-th call of ``call`` from now raise ``exc``; returns sc.raised_at."""
    sc.raise_on(call, exc, count=sc.counts.get(call, 0) + k)
    return sc.raised_at


@pytest.mark.parametrize("exc", UR_RTDE_EXCEPTIONS, ids=_EXC_IDS)
@pytest.mark.parametrize("call", STREAM_CALLS)
def test_ur_rtde_exception_while_streaming_is_a_fault_or_a_clear_error(call, exc):
    sc, r = connect()
    at = _raise_later(sc, call, exc)
    ctl = Controller(r, "rr", ControlParams(speed_fraction=0.5))
    with pytest.raises(BackendError) as err:
        ctl.move_to(goal_from(r, dx=0.05))
    assert at, f"{call} was not called 4 more times"
    _assert_stopped_cleanly(sc, r, err, at[0])
    if call in ("initPeriod", "servoJ", "waitPeriod"):  # ur_rtde commands: _call's mapping
        kind = "disconnect" if isinstance(exc, (RuntimeError, OSError)) else "command_rejected"
        assert isinstance(err.value, RobotFaultError) and err.value.kind == kind
    elif call in ("isConnected", "getSafetyMode"):  # the fault check: a lost link
        assert isinstance(err.value, RobotFaultError) and err.value.kind == "disconnect"


@pytest.mark.parametrize("exc", UR_RTDE_EXCEPTIONS, ids=_EXC_IDS)
@pytest.mark.parametrize("call", MOVEJ_CALLS)
def test_ur_rtde_exception_during_movej_is_a_fault_or_a_clear_error(call, exc):
    sc, r = connect()
    at = _raise_later(sc, call, exc, k=3 if call in ("getAsyncOperationProgressEx",) else 1)
    ctl = Controller(r, "ik", ControlParams(speed_fraction=0.25))
    with pytest.raises(BackendError) as err:
        ctl.move_to(goal_from(r, dy=0.03))
    assert at, f"{call} was not called"
    _assert_stopped_cleanly(sc, r, err, at[0])
    if call != "getActualQd":
        kind = "disconnect" if isinstance(exc, (RuntimeError, OSError)) else "command_rejected"
        assert isinstance(err.value, RobotFaultError) and err.value.kind == kind
    if call == "getAsyncOperationProgressEx" and err.value.kind != "disconnect":
        assert sc.commands()[-1] == "stopJ"  # the running moveJ is stopped


@pytest.mark.parametrize("exc", UR_RTDE_EXCEPTIONS, ids=_EXC_IDS)
def test_ur_rtde_exception_from_the_gripper_output_or_set_tcp(exc):
    sc, r = connect(gripper_output=3)
    sc.raise_on("setStandardDigitalOut", exc)
    with pytest.raises(RobotFaultError) as err:
        r.set_gripper(True)
    assert r.host in str(err.value) and "\n" not in str(err.value)
    sc2, r2 = connect()
    sc2.raise_on("setTcp", exc, count=2)  # the first setTcp is the constructor's
    with pytest.raises(RobotFaultError) as err2:
        r2.set_tool(GRIPPER)
    assert err2.value.kind == err.value.kind
    assert err.value.kind == (
        "disconnect" if isinstance(exc, (RuntimeError, OSError)) else "command_rejected"
    )


@pytest.mark.parametrize(
    "value",
    [[0.0] * 5, [0.0, 0.0, float("nan"), 0.0, 0.0, 0.0], [0.0] * 7],
    ids=["5-values", "nan", "7-values"],
)
@pytest.mark.parametrize("read", ["getActualQ", "getActualQd", "getActualTCPPose"])
def test_ur_rtde_garbage_reads_are_clear_errors(read, value):
    """ur_rtde returns the last (or an empty/invalid) vector rather than raising in some
    states: a read that is not 6 finite numbers is a one-line BackendError, never used."""
    _, r = connect()
    setattr(r._rcv, read, lambda: list(value))
    with pytest.raises(BackendError, match="returned no valid") as err:
        {"getActualQ": r.q, "getActualQd": r.qd, "getActualTCPPose": r.tcp_pose_vector}[read]()
    assert r.host in str(err.value) and "\n" not in str(err.value)


def test_stop_stops_the_stream_once_and_is_then_a_noop():
    sc, r = connect()
    r.servo(r.q())
    n = len(sc.log)
    r.stop()
    assert [c.name for c in sc.log[n:]] == ["servoStop"]
    r.stop()  # idle now: nothing more is sent
    assert len(sc.log) == n + 1
    assert r.events()[-1].kind == "stop"


def test_stop_during_a_movej_is_a_synchronous_stopj():
    """A fault during moveJ stops it with stopJ(STOPJ_DECEL, asynchronous=False): the call
    returns once the arm has stopped."""
    sc, r = connect(
        inject=[("protective_stop", {"after": "getAsyncOperationProgressEx", "count": 3})]
    )
    with pytest.raises(RobotFaultError):
        Controller(r, "ik", ControlParams(speed_fraction=0.25)).move_to(goal_from(r, dy=0.03))
    stops = [c for c in sc.log if c.name == "stopJ"]
    assert len(stops) == 1 and stops[0].args == (rtde_robot.STOPJ_DECEL, False)


@pytest.mark.parametrize("iface", ["_ctrl", "_rcv"])
def test_either_interface_disconnected_is_a_lost_link(iface):
    _, r = connect()
    r.servo(r.q())
    getattr(r, iface).isConnected = lambda: False
    with pytest.raises(RobotFaultError) as err:
        r.servo(r.q())
    assert err.value.kind == "disconnect" and "isConnected() is false" in str(err.value)


@pytest.mark.parametrize(
    ("exc", "shown"),
    [(RuntimeError("receive: socket closed"), "receive: socket closed"), (OSError(), "OSError")],
)
def test_ur_rtde_read_error_says_what_the_library_said(exc, shown):
    """A failed state read names the library's text (or its type when it has none)."""
    sc, r = connect()
    sc.raise_on("getActualQ", exc, count=sc.counts.get("getActualQ", 0) + 1)
    with pytest.raises(BackendError) as err:
        r.q()
    msg = str(err.value)
    assert msg.endswith(f"failed: {shown}") and "\n" not in msg
    r.close()


def test_a_pause_after_a_stopping_step_is_no_stall_but_one_mid_motion_is():
    """A timed piece ends at rest (its last step ~0.5 a dt^2): planning the next piece may
    take longer than the stream-gap window there (a first run compiles its kernels: 0.9 s
    measured through the real ur_rtde) without a fault; the same pause after a fast step is
    a stall. (The stand-in's clock is virtual: ``overrun`` delays it by 0.06 s, 3x the
    window, after the 5th and the 11th servoJ.)"""
    from urctl.backends.rtde.robot import STREAM_GAP_SPEED

    sc, r = connect(link=RtdeLink(max_stream_gap_s=0.02))
    sc.inject("overrun", count=5, seconds=0.06)
    sc.inject("overrun", count=11, seconds=0.06)
    q = r.q()
    slow = 0.2 * STREAM_GAP_SPEED * r.control_period  # rad per period: nearly at rest
    for _ in range(6):
        q = q + slow
        r.servo(q)  # the 6th comes after the pause: no fault
    fast = 3 * STREAM_GAP_SPEED * r.control_period  # 0.3 rad/s, inside 0.25 x the limit
    for _ in range(5):
        q = q + fast
        r.servo(q)
    with pytest.raises(RobotFaultError) as err:
        r.servo(q + fast)
    assert "fell behind" in str(err.value)
    r.close()
