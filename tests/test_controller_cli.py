"""``urctl controller`` as a command: the ready line, the dashboard through ur_rtde's
DashboardClient, clean stops (SIGTERM 0, Ctrl-C 130), one-line errors."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from controller_proc import SRC, free_host, running_controller

#: Real ur_rtde clients and controller processes are timing-sensitive: one xdist worker runs
#: them one after another (``make test`` distributes by group), not two at once.
pytestmark = pytest.mark.xdist_group("ur_rtde")

#: Seconds for the controller to start (imports, the first kinematics call) on a busy machine.
START_S = 60


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(SRC), *filter(None, [env.get("PYTHONPATH")])])
    return env


def _start_cli(*args: str) -> tuple[subprocess.Popen[str], str]:
    host = free_host()
    proc = subprocess.Popen(
        [sys.executable, "-m", "urctl.cli.main", "controller", "--host", host, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(),
    )
    assert proc.stdout is not None
    line = proc.stdout.readline()
    return proc, line


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 0), (signal.SIGINT, 130)])
def test_urctl_controller_prints_its_ports_and_stops_cleanly(sig, code):
    proc, line = _start_cli("--backend", "kinematic")
    try:
        assert "rtde 30004" in line and "dashboard 29999" in line and "script 30003" in line
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=START_S)
        assert proc.returncode == code
        assert len(err.strip().splitlines()) == (1 if code == 130 else 0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.slow  # a controller of its own: several seconds on a busy machine
def test_bad_arguments_and_a_taken_address_give_one_line_errors():
    bad = subprocess.run(
        [sys.executable, "-m", "urctl.cli.main", "controller", "--inject", "warp@1"],
        capture_output=True,
        text=True,
        env=_env(),
        timeout=START_S,
    )
    assert bad.returncode == 2
    assert len(bad.stderr.strip().splitlines()) == 1 and "warp" in bad.stderr
    with running_controller(backend="kinematic") as ctl:
        taken = subprocess.run(
            [
                sys.executable,
                "-m",
                "urctl.controller",
                "--host",
                ctl.host,
                "--backend",
                "kinematic",
            ],
            capture_output=True,
            text=True,
            env=_env(),
            timeout=START_S,
        )
    assert taken.returncode == 3
    assert len(taken.stderr.strip().splitlines()) == 1 and "another --host" in taken.stderr


def test_dashboard_answers_ur_rtde_dashboard_client():
    dashboard_client = pytest.importorskip("dashboard_client")
    with running_controller(backend="kinematic", model="ur5e") as ctl:
        d = dashboard_client.DashboardClient(ctl.host)
        d.connect()
        try:
            assert d.isConnected()
            assert d.polyscopeVersion().startswith("5.12.0.")
            assert d.getSerialNumber().isdigit()
            assert d.isInRemoteControl()
            assert d.robotmode() == "Robotmode: RUNNING"
            assert d.safetystatus() == "Safetystatus: NORMAL"
            assert d.safetymode() == "Safetymode: NORMAL"
            assert d.getRobotModel() == "UR5"
            assert not d.running()
            d.stop()  # raises unless the answer is exactly "Stopped"
            d.powerOn()
            d.brakeRelease()
        finally:
            d.disconnect()


def test_viewer_shows_the_controllers_arm():
    pytest.importorskip("viser")
    import random
    import urllib.request

    port = random.Random().randint(20000, 60000)
    with running_controller("--viewer", "--viewer-port", str(port), backend="kinematic") as ctl:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}", timeout=10) as page:
            assert page.status == 200
        assert ctl.command("quit") == "ok"
        assert ctl.proc.wait(timeout=START_S) == 0


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--cube", "1,2"], "--cube '1,2': write X,Y,Z,RX,RY,RZ (m, rad)"),
        (["--cube", "1,2,3,4,5,x"], "--cube '1,2,3,4,5,x': write X,Y,Z,RX,RY,RZ (m, rad)"),
        (
            ["--paper", "1,2,3,4,5,6,7"],
            "--paper '1,2,3,4,5,6,7': write X,Y,Z,RX,RY,RZ,WIDTH,HEIGHT (m, rad)",
        ),
    ],
)
def test_a_bad_cube_or_paper_is_one_line_before_anything_serves(argv, message, capsys):
    from urctl.cli.main import main

    assert main(["controller", "--backend", "sim", *argv]) == 2
    assert capsys.readouterr().err == f"urctl: error: {message}\n"
