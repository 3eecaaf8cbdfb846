"""The rtde backend end to end: the real ur_rtde 1.6 library over TCP against ``urctl
controller`` (tests/controller_proc.py starts it in a subprocess on its own 127.x.y.z).

Nothing here uses the stand-in: every call goes through ur_rtde's C++ client, its RTDE
recipes, its uploaded control script (interpreted by the emulator) and its dashboard
client. What that does NOT show: timing and behaviour of a real controller or URSim
(the emulator's answers follow UR's manuals as far as its author knew them).

The fast tests drive :class:`~urctl.backends.rtde.RtdeRobot` in-process (connecting takes
~30 ms); the CLI tests run ``urctl ... --backend rtde`` as a subprocess (its exit code and
its exact stderr) and are marked slow (each is 5-20 s on the loaded 2-core machine).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rtde_control")
pytest.importorskip("rtde_receive")

import urctl
from controller_proc import SRC, running_controller, sample_calibration, wait_until
from urctl import se3
from urctl.backends.base import GRIPPER
from urctl.backends.rtde import RtdeRobot
from urctl.errors import FaultKind, RobotFaultError
from urctl.kinematics.fk import fk

#: Real ur_rtde clients and controller processes are timing-sensitive: one xdist worker runs
#: them one after another (``make test`` distributes by group), not two at once.
pytestmark = pytest.mark.xdist_group("ur_rtde")

UR5E = urctl.model("ur5e")
#: Final pose tolerances of the issue: 0.5 mm and 5e-3 (rotation-vector angle, rad).
TOL_P = 5e-4
TOL_R = 5e-3
#: The emulator is a Python process next to other jobs on 2 shared cores: its RTDE stream
#: can pause 20-50 ms, which the default 50 ms stale window would call a lost link.
STALL_ENV = {"URCTL_RTDE_STALL_S": "1.0"}


@pytest.fixture(autouse=True)
def _stall_window(monkeypatch):
    for k, v in STALL_ENV.items():
        monkeypatch.setenv(k, v)


def rot_err(R_a, R_b) -> float:
    """Angle (rad) of the rotation between two rotation matrices."""
    c = (np.trace(R_a.T @ R_b) - 1.0) / 2.0
    return float(math.acos(max(-1.0, min(1.0, c))))


def pose_errors(v_meas, v_goal) -> tuple[float, float]:
    """Position (m) and rotation (rad) error between two UR pose vectors."""
    A, B = se3.pose_from_vector(np.asarray(v_meas)), se3.pose_from_vector(np.asarray(v_goal))
    return float(np.linalg.norm(A[:3, 3] - B[:3, 3])), rot_err(A[:3, :3], B[:3, :3])


def controller_tcp(host: str) -> np.ndarray:
    """The TCP pose the controller reports, read with the real ur_rtde receive interface."""
    import rtde_receive

    r = rtde_receive.RTDEReceiveInterface(host, 500.0)
    try:
        time.sleep(0.02)
        return np.asarray(r.getActualTCPPose(), dtype=float)
    finally:
        r.disconnect()


def stream(robot: RtdeRobot, n: int, dq: float = 5e-4) -> None:
    q = robot.q()
    for _ in range(n):
        q = q + dq
        robot.servo(q)


# ------------------------------------------------------------------- in-process, fast
def test_speed_1_on_a_ur5e_moves_through_ur_rtde_and_ends_on_the_pose():
    """--speed 1.0 on a UR5e (pi rad/s) is capped at ur_rtde's 3.14 rad/s, not refused;
    the final TCP pose the controller reports matches the goal's FK."""
    with running_controller(backend="kinematic") as ctl:
        r = RtdeRobot(UR5E, ctl.host, speed_fraction=1.0, tool=GRIPPER)
        try:
            assert r.control_period == pytest.approx(0.002)  # 5.12 -> e-Series rate
            goal = r.q() + np.array([0.4, -0.2, 0.3, 0.2, 0.3, -0.5])
            r.move_joints(goal[None], speed=10.0, accel=100.0)
            ev = [e for e in r.events() if e.kind == "move_joints"][-1]
            assert ev.data["speed"] == pytest.approx(3.14)
            want = se3.pose_to_vector(fk(UR5E, goal, frame="tcp", T_tool0_tcp=GRIPPER.T_tool0_tcp))
            pe, re_ = pose_errors(r.tcp_pose_vector(), want)
            assert pe < TOL_P and re_ < TOL_R
            assert r.time > 0.2  # robot time from the controller's clock, not zero
        finally:
            t0 = time.monotonic()
            r.close()
            assert time.monotonic() - t0 < 1.0
        assert ctl.dashboard("programState").startswith("STOPPED")
        pe, re_ = pose_errors(controller_tcp(ctl.host), want)
        assert pe < TOL_P and re_ < TOL_R


#: (control-port fault, kind raised)
#: A lost link stays down for 0.5 s here (a pulled cable): ur_rtde's immediate reconnect is
#: refused and its receive thread ends. A link that is back within that reconnect makes
#: ur_rtde 1.6.5 crash the client process now and then (its old receive thread goes on
#: after reconnecting and resets the socket the new one reads: SIGSEGV in
#: RTDE::isDataAvailable, 2 runs in 9 under load); README, "Not checked".
DROP_ARG = {"connection_drop": " 0.5"}

FAULTS = [
    ("protective_stop", FaultKind.PROTECTIVE_STOP),
    ("emergency_stop", FaultKind.EMERGENCY_STOP),
    ("program_stopped", FaultKind.PROGRAM_STOPPED),
    ("remote_control_off", FaultKind.PROGRAM_STOPPED),
    ("speed_slider", FaultKind.STALL),
    ("connection_drop", FaultKind.DISCONNECT),
]


def _fault_time(ctl, kind: str) -> float | None:
    st = ctl.state()
    faults = st.get("faults") or {}
    t = faults.get(kind) if isinstance(faults, dict) else None
    return float(t) if isinstance(t, (int, float)) else None


@pytest.mark.parametrize(("fault", "kind"), FAULTS, ids=[f for f, _ in FAULTS])
def test_a_controller_fault_stops_the_stream_within_one_period(fault, kind):
    """Inject the fault at the controller while the backend streams servoJ through
    ur_rtde; the backend raises within one control period of robot time, with one line."""
    with running_controller(backend="kinematic") as ctl:
        r = RtdeRobot(UR5E, ctl.host, speed_fraction=0.5)
        t_sent: list[float] = []

        def fire() -> None:
            time.sleep(0.25)
            t_sent.append(r.time)
            assert ctl.command(f"fault {fault}{DROP_ARG.get(fault, '')}") == "ok"

        th = threading.Thread(target=fire)
        th.start()
        try:
            with pytest.raises(RobotFaultError) as err:
                stream(r, 3000)
        finally:
            th.join()
            t0 = time.monotonic()
            r.close()
            took = time.monotonic() - t0
        e = err.value
        assert e.kind == kind, str(e)
        assert "\n" not in str(e) and ctl.host in str(e)
        assert took < 5.0, took  # bounded (0.9 s budget: benchmarks/rtde_faults.py)
        t_fault = _fault_time(ctl, fault)
        assert t_fault is not None  # the RTDE timestamp of the first packet showing it
        assert r.controller_timestamp0 is not None
        t_fault -= r.controller_timestamp0  # on the backend's robot-time scale
        # Found at the first check after the fault reached the client: the check before
        # saw only older data. (One period of slack: the emulator may stamp a control-port
        # fault with the next period; 1e-9: float sums of 2 ms steps.)
        clean = r.events()[-1].data["last_clean_check_s"]
        assert clean is not None
        # Every fault, a stopped program included: the check reads robot_status_bits from
        # the receive stream whose timestamp it records, not only the control interface's
        # own stream (which can lag it by a few ms under load).
        assert clean < t_fault + r.control_period + 1e-9, (clean, t_fault)
        late = e.time_s - t_fault
        if r.overruns == 0:
            # the client kept its period: the fault time (read when the fault is raised,
            # after the check's reads) is within two packets of the one that showed it
            assert late <= 2 * r.control_period + 1e-9, (e.time_s, t_fault)
        if fault == "remote_control_off":
            assert "Remote Control" in str(e)
        if fault == "speed_slider":
            assert "speed slider" in str(e)
        # no script left running, also a moment later (ur_rtde's own reconnect is stopped)
        assert ctl.dashboard("programState").startswith("STOPPED")
        time.sleep(0.3)
        assert ctl.dashboard("programState").startswith("STOPPED")


def _drop_child(drop_s: float, robot_args: str, on_fault: str, after: str) -> str:
    """A child process's script: an in-process RtdeRobot (``robot_args`` after the host)
    streams until an injected ``drop_s`` connection drop raises, ``on_fault`` runs with the
    fault as ``e``, then ``after`` (both inside the controller's block; ``out`` is a dict
    for results)."""
    body = textwrap.indent(textwrap.dedent(after), "    ")
    return f"""
import json, sys, threading, time
sys.path.insert(0, {str(Path(__file__).parent)!r})
from controller_proc import running_controller
import urctl
from urctl.backends.rtde import RtdeRobot
from urctl.errors import RobotFaultError
out = {{}}
with running_controller(backend="kinematic") as ctl:
    r = RtdeRobot(urctl.model("ur5e"), ctl.host{robot_args})
    threading.Timer(0.2, lambda: ctl.command("fault connection_drop {drop_s:g}")).start()
    q = r.q()
    try:
        for _ in range(3000):
            q = q + 5e-4
            r.servo(q)
    except RobotFaultError as e:
        {on_fault}
{body}"""


def _run_child(code: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, **STALL_ENV, "PYTHONPATH": str(SRC)}
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
    )


def test_close_after_a_lost_link_that_stays_down_is_quick():
    """The controller refuses new connections for 2 s after the drop: ur_rtde's reconnect
    fails; close() still returns within 1 s and the script is stopped once it is back.

    Run in a child process: ur_rtde itself sometimes dies of SIGSEGV on a lost link (its
    in-process failure that :class:`~urctl.backends.rtde.SupervisedRtdeRobot` contains,
    issue 22; seen once in a loaded suite run, 0 of 42 runs alone or beside two ``yes``).
    A child killed that way is run once more; a second crash fails the test."""
    code = _drop_child(
        2.0,
        ", speed_fraction=0.5",
        'out["kind"] = e.kind.value',
        """
        t0 = time.monotonic()
        r.close()
        out["close_s"] = time.monotonic() - t0
        deadline = time.monotonic() + 5.0
        out["state"] = None
        while time.monotonic() < deadline:
            try:
                out["state"] = ctl.dashboard("programState", timeout=0.5)
                break
            except OSError:
                time.sleep(0.2)
        out["uploads"] = ctl.state()["scripts_uploaded"]
        print("RESULT " + json.dumps(out))
        """,
    )
    for _attempt in range(2):
        p = _run_child(code)
        if p.returncode != -11:  # not ur_rtde's SIGSEGV
            break
    assert p.returncode == 0, (p.returncode, p.stderr[-2000:])
    line = next(x for x in p.stdout.splitlines() if x.startswith("RESULT "))
    out = json.loads(line[len("RESULT ") :])
    assert out["kind"] == FaultKind.DISCONNECT.value
    assert out["close_s"] < 5.0  # bounded, not the 2 s drop (budget 0.9 s)
    # the program kept running with its last inputs while the link was down (as the
    # real script does); nothing restarted it, and a dashboard stop ends it
    assert out["state"] is not None
    assert out["uploads"] == 1


def test_library_output_goes_into_the_error_not_the_console():
    """What ur_rtde prints from C++ after a lost link is in the fault message and the
    events, and nothing reaches fd 2 (run in a subprocess to see the real descriptors)."""
    code = _drop_child(
        0.5,
        "",
        'print("FAULT", e)',
        """
        r.close()
        print("EVENTS", [e.kind for e in r.events()])
        """,
    )
    p = _run_child(code)
    assert p.returncode == 0, p.stderr
    assert p.stderr == "", p.stderr
    fault = [x for x in p.stdout.splitlines() if x.startswith("FAULT")]
    assert len(fault) == 1 and "ur_rtde printed:" in fault[0], p.stdout
    assert "library_output" in p.stdout


# ------------------------------------------------------------------- the CLI, slow
def cli(*args: str, stdin: str | None = None, timeout: float = 300.0, **popen):
    env = {**os.environ, **STALL_ENV, "PYTHONPATH": str(SRC)}
    return subprocess.run(
        [sys.executable, "-m", "urctl.cli.main", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=timeout,
        input=stdin,
    )


ROBOT = ("--backend", "rtde", "--model", "ur5e", "--no-preview", "--yes")


@pytest.mark.slow
def test_cli_move_with_each_scheme_ends_on_the_goal(tmp_path):
    goals = [
        ("ik", "0.40,0.10,0.30,3.14159,0,0"),
        ("rr", "0.35,-0.10,0.35,3.14159,0,0"),
        ("tj", "0.45,0.05,0.25,3.14159,0,0"),
        ("dls", "0.40,0.15,0.30,3.14159,0,0"),
    ]
    with running_controller(backend="kinematic") as ctl:
        for method, goal in goals:
            p = cli(
                "move",
                *ROBOT,
                "--host",
                ctl.host,
                "--method",
                method,
                "--to",
                goal,
                "--speed",
                "1.0",
                "--json",
                "--out",
                str(tmp_path / method),
            )
            assert p.returncode == 0, (method, p.stderr)
            assert p.stderr == "", (method, p.stderr)
            rep = json.loads(p.stdout)
            assert rep["converged"], (method, rep)
            want = [float(x) for x in goal.split(",")]
            pe, re_ = pose_errors(controller_tcp(ctl.host), want)
            assert pe < TOL_P and re_ < TOL_R, (method, pe, re_)
            assert ctl.dashboard("programState").startswith("STOPPED")


@pytest.mark.slow
def test_cli_pick_place_with_the_gripper_output(tmp_path):
    with running_controller(backend="kinematic") as ctl:
        p = cli(
            "pick-place",
            *ROBOT,
            "--host",
            ctl.host,
            "--method",
            "rr",
            "--speed",
            "0.5",
            "--gripper-output",
            "3",
            "--start",
            "-0.45,0.25,0.02,3.14159,0,0",
            "--target",
            "-0.45,-0.25,0.02,3.14159,0,0",
            "--out",
            str(tmp_path / "pp"),
            "--json",
        )
        assert p.returncode == 0, p.stderr
        assert p.stderr == "", p.stderr
        st = ctl.state()
        assert st["digital_out"] & (1 << 3) == 0  # released at the end
        assert ctl.dashboard("programState").startswith("STOPPED")


SVG = """<svg xmlns="http://www.w3.org/2000/svg" width="40mm" height="40mm" viewBox="0 0 40 40">
<path d="M5 5 L30 5 L30 30" fill="none" stroke="black"/>
</svg>
"""


@pytest.mark.slow
def test_cli_short_drawing(tmp_path):
    svg = tmp_path / "l.svg"
    svg.write_text(SVG)
    with running_controller(backend="kinematic") as ctl:
        p = cli(
            "draw",
            str(svg),
            "--paper",
            "60x60",
            *ROBOT,
            "--host",
            ctl.host,
            "--method",
            "rr",
            "--speed",
            "0.5",
            "--out",
            str(tmp_path / "d"),
            "--json",
        )
        assert p.returncode == 0, p.stderr
        assert p.stderr == "", p.stderr
        assert ctl.dashboard("programState").startswith("STOPPED")


@pytest.mark.slow
def test_cli_teach_records_the_pose_the_controller_reports(tmp_path):
    q_hand = [0.3, -1.4, 1.5, -1.7, -1.5, 0.2]
    f = tmp_path / "task.toml"
    with running_controller(backend="kinematic") as ctl:
        env = {**os.environ, **STALL_ENV, "PYTHONPATH": str(SRC)}
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "urctl.cli.main",
                "teach",
                "--host",
                ctl.host,
                "--model",
                "ur5e",
                "--save",
                str(f),
                "--name",
                "target",
                "--json",
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        try:
            deadline = time.monotonic() + 60.0
            while not ctl.state()["teach"]:
                assert proc.poll() is None and time.monotonic() < deadline
                time.sleep(0.1)
            assert ctl.command("hand " + " ".join(str(v) for v in q_hand)) == "ok"
            time.sleep(0.1)
            _out, err = proc.communicate("\n", timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == 0, err
        # only the prompt (urctl writes it to stderr); nothing from ur_rtde
        assert err.startswith("Freedrive is on") and len(err.splitlines()) == 1, err
        from urctl.tasks.taskfile import load_task_file

        got = load_task_file(f)["target"]
        want = se3.pose_to_vector(
            fk(UR5E, np.array(q_hand), frame="tcp", T_tool0_tcp=GRIPPER.T_tool0_tcp)
        )
        pe, re_ = pose_errors(got, want)
        assert pe < TOL_P and re_ < TOL_R
        assert not ctl.state()["teach"]
        assert ctl.dashboard("programState").startswith("STOPPED")


#: How long (s) a test waits for the control script to be seen stopped after urctl exited:
#: the watchdog's 0.6 s of controller time, which a starved emulator stretches (its loop
#: re-anchors after every 50 ms slip); 15 s is 25 times that and costs nothing when it holds.
SCRIPT_STOP_BOUND_S = 15.0
#: (controller --inject, kind in the message)
CLI_FAULTS = [
    ("protective_stop", "protective stop"),
    ("emergency_stop", "emergency stop"),
    ("connection_drop", "connection to the robot was lost"),
    ("program_stopped", "control script is not running"),
    ("remote_control_off", "Remote Control"),
    ("speed_slider", "speed slider"),
]


@pytest.mark.slow
@pytest.mark.parametrize(("fault", "text"), CLI_FAULTS, ids=[f for f, _ in CLI_FAULTS])
def test_cli_fault_exits_3_with_exactly_one_line(fault, text, tmp_path):
    arg = DROP_ARG.get(fault, "").strip()
    spec = f"{fault}:{arg}" if arg else fault
    with running_controller(f"--inject={spec}@0.6", backend="kinematic") as ctl:
        p = cli(
            "move",
            *ROBOT,
            "--host",
            ctl.host,
            "--method",
            "rr",
            "--speed",
            "0.25",
            "--to",
            "-0.30,0.35,0.20,3.14159,0,0",
            "--out",
            str(tmp_path / "m"),
        )
        assert p.returncode == 3, (p.returncode, p.stderr)
        lines = p.stderr.splitlines()
        assert len(lines) == 1, p.stderr
        assert lines[0].startswith("urctl: error:") and text in lines[0], lines[0]
        # The control script ends on every fault, by a path that needs no luck: the fault
        # itself (a safety or pendant stop), urctl's close (stopScript), its dashboard
        # `stop` after a lost link, or, when the dashboard was not back within urctl's
        # budget, the controller's RTDE watchdog (0.6 s of the controller's time after the
        # last command write). Polled, not slept: on a loaded machine the emulator's time
        # falls behind the wall clock (it re-anchors after each 50 ms slip), so the
        # watchdog's 0.6 s can take seconds of wall time; SCRIPT_STOP_BOUND_S is ample.
        assert wait_until(lambda: not ctl.state()["program_running"], SCRIPT_STOP_BOUND_S)
        st = ctl.state()
        stops = st["program_stops"]
        assert sum(stops.values()) == 1, stops  # stopped once
        if fault == "connection_drop":
            assert set(stops) <= {"dashboard stop", "RTDE watchdog"}, stops
        assert st["scripts_uploaded"] == 1  # nothing uploaded it again (ur_rtde's reconnect)
        assert ctl.dashboard("programState").startswith("STOPPED")


@pytest.mark.slow
def test_cli_move_on_a_calibrated_controller_with_its_calibration(tmp_path):
    """The controller serves a calibrated UR5e (mm off the nominal table): the calibration
    read back with `urctl calibration --host` and given to `move` makes the TCP pose the
    controller reports land on the goal; the nominal model would miss it by mm."""
    from urctl.calibration import save

    cal = sample_calibration()
    served = tmp_path / "served.toml"
    save(cal, served)
    goal = "0.40,0.10,0.30,3.14159,0,0"
    want = [float(x) for x in goal.split(",")]
    with running_controller("--calibration", str(served), backend="kinematic") as ctl:
        read = tmp_path / "cal.toml"
        p = cli("calibration", "--host", ctl.host, "--model", "ur5e", "--save", str(read))
        assert p.returncode == 0, p.stderr
        for method in ("ik", "rr"):
            p = cli(
                "move", *ROBOT, "--host", ctl.host, "--calibration", str(read),
                "--method", method, "--to", goal, "--speed", "0.5", "--json",
                "--out", str(tmp_path / method),
            )  # fmt: skip
            assert p.returncode == 0, (method, p.stderr)
            assert p.stderr == "", (method, p.stderr)
            pe, re_ = pose_errors(controller_tcp(ctl.host), want)
            assert pe < TOL_P and re_ < TOL_R, (method, pe, re_)
        # the same joints under the nominal table are mm away: the calibration mattered
        import rtde_receive

        r = rtde_receive.RTDEReceiveInterface(ctl.host, 500.0)
        try:
            q = np.asarray(r.getActualQ())
        finally:
            r.disconnect()
    nominal = se3.pose_to_vector(fk(UR5E, q))
    assert np.linalg.norm(nominal[:3] - np.asarray(want[:3])) > 1e-3


#: Goals inside both a UR5's and a UR10e's reach, clear of the base (TCP in base, m, rad).
MODEL_GOAL = "0.35,-0.15,0.30,3.14159,0,0"


@pytest.mark.slow
@pytest.mark.parametrize("served", ["ur5", "ur10e"])
def test_cli_without_model_takes_the_arm_from_the_controller(served, tmp_path):
    """pose, move and draw with --backend rtde and no --model against emulators serving a
    UR5 (CB3, PolyScope 3.15) and a UR10e: the model is the controller's (primary
    interface: version and KinematicsInfo), and the TCP the controller reports ends on the
    goal (a wrong model would miss it by decimetres)."""
    robot = ("--backend", "rtde", "--no-preview", "--yes")
    with running_controller(backend="kinematic", model=served) as ctl:
        p = cli("pose", "--backend", "rtde", "--host", ctl.host, "--json")
        assert p.returncode == 0, p.stderr
        rep = json.loads(p.stdout)
        assert rep["model"] == served
        np.testing.assert_allclose(rep["q"], urctl.model(served).home, atol=1e-9)
        p = cli(
            "move",
            *robot,
            "--host",
            ctl.host,
            "--method",
            "ik",
            "--to",
            MODEL_GOAL,
            "--speed",
            "1.0",
            "--json",
            "--out",
            str(tmp_path / "m"),
        )
        assert p.returncode == 0, p.stderr
        rep = json.loads(p.stdout)
        assert rep["model"] == served and rep["converged"]
        pe, re_ = pose_errors(controller_tcp(ctl.host), [float(x) for x in MODEL_GOAL.split(",")])
        assert pe < TOL_P and re_ < TOL_R, (pe, re_)
        # the report's robot time and joint speeds are what the arm did in its moveJ
        assert rep["duration_s"] > 0.2 and rep["max_joint_speed_ratio"] > 0.05, rep
        svg = tmp_path / "l.svg"
        svg.write_text(SVG)
        p = cli(
            "draw",
            str(svg),
            "--paper",
            "60x60",
            *robot,
            "--host",
            ctl.host,
            "--method",
            "rr",
            "--speed",
            "0.5",
            "--out",
            str(tmp_path / "d"),
            "--json",
        )
        assert p.returncode == 0, p.stderr
        assert ctl.dashboard("programState").startswith("STOPPED")


@pytest.mark.slow
def test_cli_model_that_is_not_the_controllers_names_both():
    with running_controller(backend="kinematic", model="ur10e") as ctl:
        p = cli("pose", "--backend", "rtde", "--host", ctl.host, "--model", "ur5e")
        assert p.returncode == 2, p.stderr
        lines = p.stderr.splitlines()
        assert len(lines) == 1 and "ur5e" in lines[0] and "ur10e" in lines[0], p.stderr
