"""URScript export: a pick-and-place plan as a program (what each plan element becomes,
limits, the blends' referee), program splitting, sending, the command line, and the
exported program run on the controller emulator's simulated arm with the cube."""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from urctl.controller.urscript.offline import run_offline
from urctl.errors import InvalidInputError
from urctl.export.pick_place import export_pick_place, joint_vertices
from urctl.export.urscript import (
    Item,
    export_items,
    render_program,
    send_program,
    split_items,
)
from urctl.kinematics.fk import fk
from urctl.models import model
from urctl.se3 import pose_from_vector
from urctl.tasks.pick_place import PickPlaceTask

UR5E = model("ur5e")
START = [-0.45, 0.25, 0.02, 3.14159, 0.0, 0.0]
TARGET = [-0.40, -0.30, 0.02, 3.14159, 0.0, 0.0]


@pytest.fixture(scope="module")
def exported():
    task = PickPlaceTask(
        start=pose_from_vector(START), target=pose_from_vector(TARGET), home=UR5E.home.copy()
    )
    return export_pick_place(task, UR5E, "ik")


def test_pick_place_program_has_every_element(exported) -> None:
    result, _ = exported
    text = result.text
    lines = [ln.strip() for ln in text.splitlines()]
    assert lines[0] == "def urctl_pick_place():" and lines[-1] == "end"
    body = [ln for ln in lines[1:-1] if not ln.startswith("#")]
    assert body[0] == "set_tcp(p[0, 0, 0.15, 0, 0, 0])"  # the TCP first
    for name in ("home", "above_pick", "at_pick", "grip", "above_place", "at_place", "release"):
        assert any(ln.endswith(f"# {name}") for ln in body), name  # a comment per waypoint
    assert sum(ln.startswith("movej(") for ln in body) == 3
    assert sum(ln.startswith("movel(") for ln in body) == 4
    assert "set_tool_digital_out(0, True)  # grip" in body
    assert "set_tool_digital_out(0, False)  # release" in body
    assert any(ln.startswith("set_payload(0.06,") for ln in body)


def test_speeds_within_the_plans_limits_and_blends_within_the_overlap_rule(exported) -> None:
    result, _ = exported
    moves = [it for it in result.items if it.kind.startswith("move")]
    # speed_fraction 0.5 of 180 deg/s and the planner's 0.98 margin: v <= qd_max
    for it in moves:
        if it.kind == "movej":
            assert it.v <= float(np.max(UR5E.qd_max)) + 1e-9
    # each radius at most half of the adjacent moves' TCP travel
    pts = [
        (fk(UR5E, it.q) @ pose_from_vector([0, 0, 0.15, 0, 0, 0]))[:3, 3]
        if it.kind == "movej"
        else it.T[:3, 3]
        for it in moves
    ]
    for k in range(1, len(moves) - 1):
        own = np.linalg.norm(pts[k] - pts[k - 1])
        nxt = np.linalg.norm(pts[k + 1] - pts[k])
        assert moves[k].r <= 0.5 * min(own, nxt) + 1e-12
    assert [b["waypoint"] for b in result.blends] == ["above_pick", "above_pick", "above_place"]
    for b in result.blends:
        # the TCP passes inside the blend sphere, never farther out than the radius
        assert 0.0 < b["deviation_m"] < b["r_written_m"]
        # the plan's blends (130 mm radius) pass farther from the waypoints than the
        # program's (cut to half the 150 mm approach by UR's overlap rule)
        assert b["plan_deviation_m"] > b["deviation_m"]


def test_program_time_close_to_the_streamed_plan(exported) -> None:
    result, plan = exported
    assert result.min_clearance_m >= 0.0
    # robot time (not wall clock): UR trapezoids + blends vs the time-optimal plan
    assert abs(result.duration_s / plan.total_duration_s - 1.0) < 0.10


def test_referee_halves_radii_until_the_run_is_free() -> None:
    q0 = UR5E.home.copy()
    T0 = fk(UR5E, q0)
    a = T0.copy()
    a[0, 3] += 0.1
    b = a.copy()
    b[1, 3] += 0.1
    items = [
        Item("movel", "corner", T=a, v=0.2, a=1.2, r=0.04, r_plan=0.04),
        Item("movel", "end", T=b, v=0.2, a=1.2),
    ]
    corner = a[:3, 3]

    def free(Q, held):  # a stand-in obstacle: the TCP must pass within 10 mm of the corner
        d = np.linalg.norm(np.asarray(fk(UR5E, Q))[:, :3, 3] - corner, axis=1).min()
        return d < 0.010, 0.0

    res = export_items(items, UR5E, q0, np.eye(4), free)
    assert res.halvings >= 1 and items[0].r < 0.04
    assert res.blends[0]["deviation_m"] < 0.010


def test_joint_vertices_keeps_only_turns() -> None:
    a, b, c = np.zeros(6), np.full(6, 0.5), np.array([1.0, 0.5, 0.5, 0.5, 0.5, 0.0])
    path = np.vstack([np.linspace(a, b, 20), np.linspace(b, c, 20)[1:]])
    np.testing.assert_allclose(joint_vertices(path), [a, b, c], atol=1e-12)


def test_long_programs_split_into_parts_ending_at_rest() -> None:
    q = UR5E.home.copy()
    items = [Item("movej", f"w{i}", q=q, v=1.0, a=1.0, r=0.01) for i in range(1203)]
    parts = split_items(items, 500)
    assert [sum(it.kind == "movej" for it in p) for p in parts] == [500, 500, 203]
    assert parts[0][-1].r == 0.0 and parts[1][-1].r == 0.0
    # with stops in the part, it is cut after the last stop (no blend dropped)
    items = [
        Item("movej", f"w{i}", q=q, v=1.0, a=1.0, r=0.0 if i % 7 == 0 else 0.01) for i in range(12)
    ]
    parts = split_items(items, 10)
    assert [len(p) for p in parts] == [8, 4]
    assert sum(it.r == 0.0 for p in parts for it in p) == 2  # the stops at 0 and 7, no new one


def test_render_refuses_bad_names_and_the_text_runs() -> None:
    with pytest.raises(InvalidInputError):
        render_program([], "not a name", np.eye(4))
    text = render_program(
        [Item("movej", "a", q=UR5E.home + 0.1, v=1.0, a=1.4), Item("sleep", "wait", t=0.1)],
        "two",
        np.eye(4),
    )
    r = run_offline(text, UR5E, UR5E.home)
    assert r.finished and r.error is None


def test_send_program_writes_to_the_script_port() -> None:
    with pytest.raises(InvalidInputError):
        send_program("def a():\nend\n", "127.0.0.1", 8080)
    got: list[bytes] = []
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    port = srv.getsockname()[1]

    def serve() -> None:
        conn, _ = srv.accept()
        with conn:
            while chunk := conn.recv(4096):
                got.append(chunk)

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    import urctl.export.urscript as ex

    orig = ex.socket.create_connection
    try:  # the port check allows 30001-30003 only; connect the test server instead
        ex.socket.create_connection = lambda addr, timeout: orig(("127.0.0.1", port), timeout)  # type: ignore[assignment]
        send_program("def a():\n  sleep(0.1)\nend\n", "127.0.0.1", 30002)
    finally:
        ex.socket.create_connection = orig  # type: ignore[assignment]
    th.join(2.0)
    srv.close()
    assert b"".join(got) == b"def a():\n  sleep(0.1)\nend\n"


def _urctl(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    src = Path(__file__).resolve().parent.parent / "src"
    return subprocess.run(
        [sys.executable, "-m", "urctl", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env={"PYTHONPATH": str(src), "PATH": "/usr/bin:/bin", "MUJOCO_GL": "egl"},
        timeout=600,
    )


@pytest.mark.slow
def test_cli_export_writes_the_program(tmp_path: Path) -> None:
    (tmp_path / "task.toml").write_text(f'start = {START}\ntarget = {TARGET}\nmodel = "ur5e"\n')
    r = _urctl("export", "task.toml", "--urscript", "pp.script", "--json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "pp.script").read_text()
    assert text.startswith("def urctl_pick_place():")
    bad = _urctl("export", "task.toml", "--send", cwd=tmp_path)
    assert bad.returncode == 2 and "--send needs --host" in bad.stderr


@pytest.mark.slow
@pytest.mark.xdist_group("ur_rtde")
def test_exported_pick_place_runs_on_the_controller_sim(exported) -> None:
    """The cube lands within 5 mm of the target, the arm touches nothing, the cycle is
    within 10 % of the streamed plan's robot time (the program runs in real time, ~4 s)."""
    pytest.importorskip("mujoco")
    from controller_proc import free_host
    from urctl.controller import Cell, Serving, build_controller

    result, plan = exported
    host = free_host()
    ctl = build_controller(
        Cell("ur5e", "sim", tool="gripper", cube=START), Serving(host=host, control_port=0)
    )
    ctl.start()
    try:
        with socket.create_connection((host, 30002), timeout=5.0) as s:
            s.sendall(result.text.encode())
        deadline = time.monotonic() + 60.0
        while ctl.script.program is None and time.monotonic() < deadline:
            time.sleep(0.01)
        prog = ctl.script.program
        while prog is not None and prog.running and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.3)
        with ctl.state.lock:
            cube = ctl.robot.object_pose("cube")[:3, 3]
            collisions = ctl.robot.collisions()["total"]
    finally:
        ctl.close()
    assert prog is not None and prog.error is None and not prog.running
    assert np.linalg.norm(cube - np.array(TARGET[:3])) < 0.005
    assert collisions == 0
    assert abs(prog.time / plan.total_duration_s - 1.0) < 0.10


def test_thin_keeps_the_curve_within_tolerance() -> None:
    from urctl.export.draw import THIN_TOL_M, thin

    line = np.linspace([0.0, 0.0, 0.0], [0.1, 0.0, 0.0], 50)
    assert thin(line, np.zeros(50, dtype=bool)).tolist() == [0, 49]
    a = np.linspace(0, np.pi, 400)
    arc = np.c_[0.02 * np.cos(a), 0.02 * np.sin(a), np.zeros_like(a)]
    keep = np.zeros(400, dtype=bool)
    keep[200] = True  # a stop is always kept
    idx = thin(arc, keep)
    assert 200 in idx and idx[0] == 0 and idx[-1] == 399
    # every dropped point within the tolerance of the kept polyline
    kept = arc[idx]
    for p in arc:
        d = min(
            np.linalg.norm(np.cross(p - kept[i], kept[i + 1] - kept[i]))
            / np.linalg.norm(kept[i + 1] - kept[i])
            for i in range(len(kept) - 1)
        )
        assert d <= THIN_TOL_M + 1e-12


@pytest.mark.slow
def test_drawing_program_pen_outputs_and_path() -> None:
    """Two strokes: pen output up and down around each, movep through the points, the
    commanded pen-down path within 0.5 mm of the strokes (the interpreter's ideal arm)."""
    from urctl.export.draw import export_drawing, trace_to_plan_m
    from urctl.tasks.draw import T_base_paper_from_tcp
    from urctl.tasks.draw.session import default_corner
    from urctl.tools import PEN

    strokes = [
        np.array([[20.0, 20.0], [80.0, 20.0], [80.0, 60.0]]),
        np.c_[
            100 + 20 * np.cos(np.linspace(0, 6.2, 60)), 100 + 20 * np.sin(np.linspace(0, 6.2, 60))
        ],
    ]
    T = T_base_paper_from_tcp(default_corner((210.0, 297.0)))
    result, rep = export_drawing(strokes, T, UR5E)
    body = result.text.splitlines()
    assert sum("set_tool_digital_out(1, True)" in ln for ln in body) == 2
    assert sum("set_tool_digital_out(1, False)" in ln for ln in body) == 2
    assert sum(ln.strip().startswith("movep(") for ln in body) > 10
    assert abs(result.duration_s / rep.drawing_time_s - 1.0) < 0.10
    run = run_offline(render_program(result.items, "d", PEN.T_tool0_tcp), UR5E, UR5E.home)
    P = np.asarray(fk(UR5E, run.q) @ PEN.T_tool0_tcp)[:, :3, 3]
    Pp = (np.linalg.inv(T) @ np.c_[P, np.ones(len(P))].T).T[:, :3]
    down = Pp[:, 2] < 0.0005  # the tip at or below the paper (press 2 mm)
    assert np.any(down)
    assert trace_to_plan_m(Pp[down], strokes).max() < 0.0005


@pytest.mark.xdist_group("ur_rtde")
def test_send_parts_waits_for_each_part_on_the_controller() -> None:
    """Three moves in parts of two: the second part goes once the first has stopped, and
    the arm ends at the last move's joints."""
    from controller_proc import free_host
    from urctl.controller import Cell, Serving, build_controller
    from urctl.export.urscript import send_parts

    q = UR5E.home.copy()
    targets = [q + d for d in (0.1, 0.2, 0.3)]
    items = [Item("movej", f"w{i}", q=t, v=1.0, a=2.0) for i, t in enumerate(targets)]
    parts = [render_program(p, f"part{i}", np.eye(4)) for i, p in enumerate(split_items(items, 2))]
    assert len(parts) == 2
    host = free_host()
    ctl = build_controller(Cell("ur5e", "kinematic"), Serving(host=host, control_port=0))
    ctl.start()
    try:
        send_parts(parts, host, 30003, part_timeout_s=30.0)
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            prog = ctl.script.program
            if prog is not None and prog.name == "part1" and not prog.running:
                break
            time.sleep(0.02)
        q_end = ctl.robot.q().copy()
    finally:
        ctl.close()
    # the program writes joints with 6 decimals (1 urad)
    np.testing.assert_allclose(q_end, targets[-1], atol=1e-6)


@pytest.mark.slow
def test_cli_move_and_draw_write_programs(tmp_path: Path) -> None:
    r = _urctl(
        "move",
        "--model",
        "ur5e",
        "--to=-0.4,0.3,0.2,3.14,0,0",
        "--urscript",
        "mv.script",
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    assert "movej([" in (tmp_path / "mv.script").read_text()
    r = _urctl(
        "move",
        "--model",
        "ur5e",
        "--by",
        "0,0,0.1",
        "--straight",
        "--urscript",
        "l.script",
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    assert "movel(p[" in (tmp_path / "l.script").read_text()
    smiley = Path(__file__).resolve().parent.parent / "src/urctl/tasks/draw/assets/smiley.png"
    r = _urctl("draw", str(smiley), "--model", "ur5e", "--urscript", "d.script", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "d.script").read_text()
    assert text.startswith("def urctl_drawing():") and "movep(p[" in text
