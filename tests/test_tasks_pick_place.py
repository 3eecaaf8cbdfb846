"""Pick-and-place (issue 5): the waypoint sequence, the tool-frame offset, checks before
motion (kinematic backend), and one full run per scheme in the MuJoCo simulation."""

from __future__ import annotations

import numpy as np
import pytest

from urctl import se3
from urctl.backends.base import GRIPPER, NO_TOOL, Tool
from urctl.backends.kinematic import KinematicRobot
from urctl.control.schemes import METHODS, ControlParams
from urctl.errors import InvalidPoseError, SafetyError, UnreachablePoseError, UrctlError
from urctl.kinematics.fk import fk
from urctl.models import DEFAULT_HOME as HOME
from urctl.models import model
from urctl.tasks.pick_place import (
    STRAIGHT_APPROACH_M,
    PickPlaceOptions,
    PickPlaceTask,
    plan_waypoints,
    run_pick_place,
)

UR5 = model("ur5")
START = se3.pose_from_vector([-0.45, 0.25, 0.02, np.pi, 0.0, 0.0])
TARGET = se3.pose_from_vector([-0.40, -0.30, 0.02, np.pi, 0.0, 0.0])

EXPECTED = [
    ("home", "scheme"),
    ("above_pick", "scheme"),
    ("at_pick", "straight"),
    ("grip", "grip"),
    ("above_pick", "straight"),
    ("above_place", "scheme"),
    ("at_place", "straight"),
    ("release", "release"),
    ("above_place", "straight"),
]

# The run layer's tolerances (urctl.runs.pick_place.TOL_P_M and TOL_R): 0.1 mm and 1e-3.
TOL_P = 1e-4
TOL_R = 1e-3


def _tilted_tool() -> Tool:
    """A tool whose TCP is off the flange axis and rotated: 3 cm / -2 cm sideways, 17 cm
    out, turned 30 deg about the flange z and 10 deg about its x."""
    T = np.eye(4)
    T[:3, :3] = se3.so3_exp([0.0, 0.0, np.radians(30)]) @ se3.so3_exp([np.radians(10), 0.0, 0.0])
    T[:3, 3] = [0.03, -0.02, 0.17]
    return Tool("offset-gripper", T, "gripper")


class SpyRobot(KinematicRobot):
    """Kinematic robot that counts every command it receives."""

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self.servo_calls = 0
        self.stop_calls = 0

    def servo(self, q_target):
        self.servo_calls += 1
        super().servo(q_target)

    def stop(self):
        self.stop_calls += 1
        super().stop()


def test_waypoint_sequence_names_kinds_and_frames():
    task = PickPlaceTask(start=START, target=TARGET, home=HOME, z_offset=0.15, tool=GRIPPER)
    wps = plan_waypoints(task, UR5)
    assert [(w.name, w.kind) for w in wps] == EXPECTED
    up = np.array([0.0, 0.0, 0.15])
    frames = {i: w.T_base_tcp for i, w in enumerate(wps)}
    # Exact copies and additions: 1e-12 m is float64 round-off on 0.5 m values.
    np.testing.assert_allclose(frames[0], fk(UR5, HOME) @ GRIPPER.T_tool0_tcp, atol=1e-12)
    np.testing.assert_allclose(frames[1][:3, 3], START[:3, 3] + up, atol=1e-12)
    np.testing.assert_allclose(frames[2], START, atol=1e-12)
    assert frames[3] is None and frames[7] is None  # gripper events carry no frame
    np.testing.assert_allclose(frames[4], frames[1], atol=1e-12)
    np.testing.assert_allclose(frames[5][:3, 3], TARGET[:3, 3] + up, atol=1e-12)
    np.testing.assert_allclose(frames[6], TARGET, atol=1e-12)
    np.testing.assert_allclose(frames[8], frames[5], atol=1e-12)
    # Approach frames keep the grasp orientation (straight-down approach).
    np.testing.assert_allclose(frames[1][:3, :3], START[:3, :3], atol=1e-12)


def test_approach_is_raised_along_world_up_for_a_tilted_base():
    T_world_base = np.eye(4)
    T_world_base[:3, :3] = se3.so3_exp([0.2, -0.1, 0.7])
    task = PickPlaceTask(
        start=START, target=TARGET, home=HOME, z_offset=0.1, T_world_base=T_world_base
    )
    above = plan_waypoints(task, UR5)[1].T_base_tcp
    d_world = T_world_base[:3, :3] @ (above[:3, 3] - START[:3, 3])
    # World z only, 0.1 m: round-off on a rotated 0.1 m vector (1e-12 m).
    np.testing.assert_allclose(d_world, [0.0, 0.0, 0.1], atol=1e-12)


@pytest.mark.parametrize("method", ["ik", "rr"])
@pytest.mark.parametrize("blend", [True, False])
def test_tool_offset_puts_the_tcp_not_the_flange_on_every_frame(method, blend):
    tool = _tilted_tool()
    robot = KinematicRobot(UR5, q0=HOME)
    task = PickPlaceTask(start=START, target=TARGET, home=HOME, z_offset=0.12, tool=tool)
    rep = run_pick_place(
        robot,
        task,
        method,
        ControlParams(tol_p=TOL_P, tol_r=TOL_R, speed_fraction=1.0),
        options=PickPlaceOptions(blend=blend),
    )
    assert rep.success, rep.message
    wps = plan_waypoints(task, UR5)
    for wp, mv, row in zip(wps, rep.moves, rep.waypoints, strict=True):
        if wp.T_base_tcp is None:
            continue
        if row["pass_through"]:
            # a blended waypoint is passed within the blend radius (the motion leaves the
            # straight line that far from it; its row's error is the closest approach)
            assert blend and row["position_error_m"] <= task.z_offset - STRAIGHT_APPROACH_M
            continue
        q_end = mv.log.q_meas[-1] if mv.log.q_meas else robot.q()
        T_tcp = fk(UR5, q_end) @ tool.T_tool0_tcp
        # The controller stops inside its tolerances, measured here independently by fk.
        assert se3.position_error(T_tcp, wp.T_base_tcp) <= TOL_P * (1 + 1e-6), wp.name
        assert se3.rotation_error(T_tcp, wp.T_base_tcp) <= TOL_R * (1 + 1e-6), wp.name
        # The flange itself is the tool's 0.18 m offset away: the offset was applied.
        flange_err = se3.position_error(fk(UR5, q_end), wp.T_base_tcp)
        assert flange_err == pytest.approx(
            np.linalg.norm(tool.T_tool0_tcp[:3, 3]), abs=2e-4
        )  # TOL_P x2
    # Gripper events happened in order on the robot.
    assert [e.kind for e in robot.events()] == ["grip", "release"]


def test_report_of_a_kinematic_run():
    robot = KinematicRobot(UR5, q0=HOME)
    # no tool: the flange goes to the frames, raised 10 cm so the wrist clears the table
    up = np.eye(4)
    up[2, 3] = 0.1
    task = PickPlaceTask(start=up @ START, target=up @ TARGET, home=HOME, tool=NO_TOOL)
    events = []
    seen = []
    rep = run_pick_place(
        robot,
        task,
        "dls",
        options=PickPlaceOptions(
            on_event=lambda k, d: events.append(k),
            on_waypoint=lambda i, n, name: seen.append((i, n, name)),
        ),
    )
    d = rep.to_dict()
    assert d["success"] is True and d["message"] == ""
    assert d["backend"] == "kinematic" and d["model"] == "ur5" and d["method"] == "dls"
    assert [w["name"] for w in d["waypoints"]] == [n for n, _ in EXPECTED]
    assert [s[2] for s in seen] == [n for n, _ in EXPECTED] and {s[1] for s in seen} == {9}
    assert events.count("waypoint") == 9 and events.index("grip") < events.index("release")
    assert d["collisions"] is None  # the kinematic backend has no contact model
    assert d["object_final_error_m"] is None  # no object without a simulation
    # Default ControlParams speed fraction is the upper bound of the commanded speed ratio.
    assert 0.0 < d["max_joint_speed_ratio"] <= ControlParams().speed_fraction + 1e-9
    assert d["min_table_clearance_m"] > 0.0
    assert d["total_duration_s"] == pytest.approx(
        sum(w["duration_s"] for w in d["waypoints"]), abs=1e-9
    )
    assert d["fault"] is None


def _frame(x, y, z, rx=np.pi, ry=0.0, rz=0.0):
    return se3.pose_from_vector([x, y, z, rx, ry, rz])


@pytest.mark.parametrize(
    ("which", "frame", "error", "words"),
    [
        ("start", _frame(-2.0, 0.25, 0.02), UnreachablePoseError, ["start frame", "out of reach"]),
        ("target", _frame(-0.4, -1.9, 0.3), UnreachablePoseError, ["target", "out of reach"]),
        ("start", _frame(-0.45, 0.25, -0.05), SafetyError, ["start frame", "below the table"]),
        ("target", _frame(-0.40, -0.30, -0.01), SafetyError, ["target frame", "below the table"]),
        (
            "start",
            _frame(-0.45, 0.25, 0.02, 0.0, 0.0, 0.0),
            SafetyError,
            ["start frame", "points away"],
        ),
        (
            "target",
            _frame(-0.40, -0.30, 0.2, np.pi / 2, 0, 0),
            SafetyError,
            ["target frame", "points away"],
        ),
    ],
)
def test_bad_frames_are_refused_before_any_motion(which, frame, error, words):
    robot = SpyRobot(UR5, q0=HOME)
    frames = {"start": START, "target": TARGET, which: frame}
    task = PickPlaceTask(start=frames["start"], target=frames["target"], home=HOME)
    with pytest.raises(error) as exc:
        run_pick_place(robot, task, "rr")
    msg = str(exc.value)
    for w in words:
        assert w in msg
    assert "\n" not in msg
    assert robot.servo_calls == 0 and robot.time == 0.0
    np.testing.assert_array_equal(robot.q(), HOME)  # not moved at all
    assert robot.events() == []  # no grip either


def test_non_orthonormal_frame_is_refused_naming_it():
    bad = START.copy()
    bad[:3, :3] *= 1.01  # a scaled rotation: |R^T R - I| = 0.02
    robot = SpyRobot(UR5, q0=HOME)
    with pytest.raises(InvalidPoseError, match=r"target frame.*orthonormal"):
        run_pick_place(robot, PickPlaceTask(start=START, target=bad, home=HOME), "ik")
    assert robot.servo_calls == 0


def test_keyboard_interrupt_stops_the_robot():
    robot = SpyRobot(UR5, q0=HOME)

    def observer(t, q, qc, pe, re):
        if t > 0.5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_pick_place(
            robot,
            PickPlaceTask(start=START, target=TARGET, home=HOME),
            "rr",
            options=PickPlaceOptions(observer=observer),
        )
    assert robot.stop_calls >= 1


# -- the issue-5 acceptance runs, in the MuJoCo simulation ---------------------------------


@pytest.mark.sim
@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS)
def test_each_scheme_picks_and_places_the_cube_in_sim(method):
    from urctl.backends import make_backend

    robot = make_backend("sim", UR5, q0=HOME, tool=GRIPPER)
    try:
        task = PickPlaceTask(start=START, target=TARGET, home=HOME, z_offset=0.15, tool=GRIPPER)
        params = ControlParams(speed_fraction=0.5, tol_p=TOL_P, tol_r=TOL_R)
        rep = run_pick_place(robot, task, method, params)
        qd_log = robot.tracking_log().qd
    finally:
        robot.close()
    assert rep.success, rep.message
    assert [w["name"] for w in rep.waypoints] == [n for n, _ in EXPECTED]
    for w in rep.waypoints:
        if w["pass_through"]:  # blended (issue 15): passed within the blend radius
            assert w["position_error_m"] <= task.z_offset - STRAIGHT_APPROACH_M, w
            continue
        # Issue 5's acceptance bounds: 0.5 mm and 5e-3 at every waypoint reached.
        assert w["position_error_m"] <= 5e-4, w
        assert w["rotation_error"] <= 5e-3, w
    # Issue 5: the cube within 5 mm of the target.
    assert rep.object_final_error_m is not None and rep.object_final_error_m <= 5e-3
    assert rep.collisions == 0, rep.collision_detail
    # Commanded speeds within the requested fraction of the limits (filter's own bound) ...
    assert rep.max_joint_speed_ratio <= params.speed_fraction + 1e-9
    # ... and measured MuJoCo joint speeds within the limits themselves.
    assert np.max(np.abs(qd_log) / UR5.qd_max) <= 1.0
    # Issue 5: the whole task in at most 20 s of robot time.
    assert rep.total_duration_s <= 20.0


def test_run_refuses_an_unknown_method_before_motion():
    robot = SpyRobot(UR5, q0=HOME)
    with pytest.raises(UrctlError, match="unknown method"):
        run_pick_place(robot, PickPlaceTask(start=START, target=TARGET, home=HOME), "spline")
    assert robot.servo_calls == 0


#: Issue 15's cycle-time bounds at --speed 1.0 (robot time, gripper dwells included).
CYCLE_BOUND_S = {"ik": 3.5, "dls": 3.5, "rr": 4.5, "tj": 4.5}


@pytest.mark.sim
@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS)
def test_blended_cycle_at_full_speed_in_sim(method):
    from urctl.backends import make_backend

    robot = make_backend("sim", UR5, q0=HOME, tool=GRIPPER)
    try:
        task = PickPlaceTask(start=START, target=TARGET, home=HOME, z_offset=0.15, tool=GRIPPER)
        rep = run_pick_place(robot, task, method, ControlParams(speed_fraction=1.0))
        qd_meas = robot.tracking_log().qd
        grips = [e for e in robot.events() if e.kind == "grip"]
    finally:
        robot.close()
    assert rep.success, rep.message
    assert rep.total_duration_s <= CYCLE_BOUND_S[method]
    for w in rep.waypoints:
        if not w["pass_through"]:
            assert w["position_error_m"] <= 5e-4, w  # issue 15: exact points within 0.5 mm
    # the cube was really gripped and carried (55 cm) to within 5 mm of the target
    assert grips and grips[0].data["object"] == "cube"
    assert rep.object_final_error_m is not None and rep.object_final_error_m <= 5e-3
    assert rep.collisions == 0, rep.collision_detail
    # no joint over its limits: the commands the controller streamed (finite differences
    # over one 2 ms period; the trajectories use 98 % of the limits, the law's corrections
    # ride on top, clamped at the acceleration limit) and MuJoCo's measured joint speeds
    dt = 0.002
    q = np.concatenate([np.asarray(m.log.q_cmd).reshape(-1, 6) for m in rep.moves if m.log.q_cmd])
    v = np.diff(q, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    assert np.max(np.abs(v) / UR5.qd_max) <= 1.0
    # (the controller clamps a step's change at the limit exactly: 1e-9 is its round-off,
    # positions ~1 rad with 1e-16 error over dt^2 = 4e-6 s^2)
    assert np.max(np.abs(a) / UR5.qdd_max) <= 1.0 + 1e-9
    assert np.max(np.abs(qd_meas) / UR5.qd_max) <= 1.0
    # the report's split adds up, and blending beat the unblended bound
    assert sum(rep.time_split.values()) == pytest.approx(rep.total_duration_s, abs=1e-6)
    assert rep.lower_bound_s is not None and rep.total_duration_s < rep.lower_bound_s


#: Off the demo's frames, across the base (issue 15's sweep, benchmarks/pick_place_sweep.py
#: seed 0, pair 18): from in front of the base (-y) to behind and left of it, random yaws.
#: Timed for the joint limits alone the carry's centripetal acceleration made the cube
#: creep 10.6 mm out of the fingers (MuJoCo's soft contact, far inside the cone, with the
#: cube's then default 0.02 s contact time constant).
ACROSS_START = se3.pose_from_vector([-0.1008, -0.6596, 0.02, 1.1982, -2.9041, 0.0])
ACROSS_TARGET = se3.pose_from_vector([0.3884, 0.2334, 0.02, 3.0963, 0.5313, 0.0])


def test_carry_limit_from_the_grip():
    from urctl.backends.sim.robot import with_tool
    from urctl.control.carry import sim_grip_creep_s
    from urctl.tasks.pick_place import (
        CUBE_MASS_KG,
        GRIP_SAFETY_FACTOR,
        PAD_FRICTION,
        SLIP_BUDGET_M,
        carry_limit,
    )

    lim = carry_limit(GRIPPER, CUBE_MASS_KG)
    # two pads of 30 N at friction 1.2 hold 72 N: (72 / 0.06 - 9.81) / 2 = 595 m/s^2
    # (1e-12: the same arithmetic)
    cone = (2 * PAD_FRICTION * 30.0 / CUBE_MASS_KG - 9.81) / GRIP_SAFETY_FACTOR
    assert lim.accel_max == pytest.approx(cone, rel=1e-12)
    assert lim.creep_s == sim_grip_creep_s() and lim.slip_budget_m == SLIP_BUDGET_M
    # along the closing axis: mass over both fingers' damping (2 x 30 N / 0.1 s = 600 N s/m)
    assert lim.axial_creep_s == pytest.approx(CUBE_MASS_KG / 600.0, rel=1e-12)
    assert lim.finger_creep_s == pytest.approx(0.14 / 600.0, rel=1e-12)
    assert carry_limit(with_tool(GRIPPER, carry_accel_max=4.0), 1.0).accel_max == 4.0
    with pytest.raises(SafetyError, match="cannot hold"):
        carry_limit(with_tool(GRIPPER, grip_force=1.0), 1.0)


@pytest.mark.sim
@pytest.mark.slow
def test_cube_carried_across_the_base_at_full_speed_lands_within_5mm():
    from urctl.backends import make_backend
    from urctl.tasks.pick_place import SLIP_BUDGET_M

    robot = make_backend("sim", UR5, q0=HOME, tool=GRIPPER)
    try:
        task = PickPlaceTask(ACROSS_START, ACROSS_TARGET, home=HOME, z_offset=0.15, tool=GRIPPER)
        rep = run_pick_place(robot, task, "ik", ControlParams(speed_fraction=1.0))
        grips = [e for e in robot.events() if e.kind == "grip"]
    finally:
        robot.close()
    assert rep.success, rep.message
    assert grips and grips[0].data["object"] == "cube"
    # issue 15: the cube within 5 mm of the target (placed 1.9 mm off in 3.35 s, measured,
    # with the cube on the pads' 3 ms contact; 2.5 mm in 6.4 s on the 11.5 ms one, whose
    # creep slowed the carry more; 10.6 mm off in 3.0 s timed for the joint limits alone)
    assert rep.object_final_error_m is not None and rep.object_final_error_m <= 5e-3
    assert rep.collisions == 0, rep.collision_detail
    for w in rep.waypoints:
        if not w["pass_through"]:
            assert w["position_error_m"] <= 5e-4, w
    # the carrying motion was slowed until the creep model's slip was within its budget
    carry = rep.plans[1]
    assert carry.vp_accel_max is not None and carry.predicted_slip_m <= SLIP_BUDGET_M


@pytest.mark.parametrize("tool", [GRIPPER, _tilted_tool()], ids=["gripper", "offset-gripper"])
def test_the_held_cube_joins_the_model_where_the_gripper_holds_it(tool, monkeypatch):
    """While gripped, the cube the collision model carries is the cube the task picked: its
    centre at the pick frame (the task's start, where the cube was put), and the model's
    distance to an obstacle 10 mm beyond the cube no larger than coal's distance from the real
    cube (a box at the pick frame) to it. (Issue 21: a cube placed at the flange instead of the
    TCP passed the suite before.)"""
    coal = pytest.importorskip("coal")
    from urctl.collision import Scene, Sphere, checker
    from urctl.control.loop import Controller
    from urctl.tasks.pick_place import CUBE_SIZE

    seen = []
    set_held = Controller.set_held

    def spy(self, held):
        seen.append((held, self.q_cmd.copy()))
        set_held(self, held)

    monkeypatch.setattr(Controller, "set_held", spy)
    task = PickPlaceTask(start=START, target=TARGET, home=HOME, tool=tool)
    rep = run_pick_place(KinematicRobot(UR5, q0=HOME), task, "ik", ControlParams(TOL_P, TOL_R))
    assert rep.success
    # the last grasp is the run's (the approach check before motion holds the cube too)
    held, q_grip = [(h, q) for h, q in seen if h is not None][-1]
    T_base_cube = fk(UR5, q_grip) @ held.T_tool0_object
    # the arm stopped at the pick frame within the run's 0.1 mm tolerance
    assert np.linalg.norm(T_base_cube[:3, 3] - START[:3, 3]) < 2 * TOL_P
    assert held.size_m == CUBE_SIZE
    # an obstacle 10 mm below the real cube's bottom face (the tool points down at the pick),
    # checked with the arm 10 m above the table so only the obstacle is near
    p = START[:3, 3] - np.array([0.0, 0.0, CUBE_SIZE / 2 + 0.01 + 0.005])
    ball = Sphere(center=tuple(p), radius=0.005)
    far = np.eye(4)
    far[2, 3] = 10.0
    chk = checker(UR5, Scene(obstacles=(ball,), T_world_base=far), tool, held)
    d_model = float(chk.distance(q_grip))
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    T_cube = coal.Transform3s(START[:3, :3], START[:3, 3])
    d_coal = coal.distance(
        coal.Box(CUBE_SIZE, CUBE_SIZE, CUBE_SIZE),
        T_cube,
        coal.Sphere(0.005),
        coal.Transform3s(np.eye(3), p),
        req,
        res,
    )
    assert d_coal == pytest.approx(0.01, abs=1e-9)  # the reference is what was built
    assert d_model <= d_coal + 1e-9  # sound: the model's cube contains the real one


def test_pick_place_and_draw_keep_the_margins_asked_for(tmp_path, capsys):
    """--margins on pick-place and draw reach the controller: the report names them, and a
    table margin of 200 mm refuses the pick (0.02 m above the table) before any motion."""
    import json

    from urctl.cli.main import main

    frames = ["--start=-0.45,0.25,0.02,3.14159,0,0", "--target=-0.45,-0.25,0.02,3.14159,0,0"]
    base = ["pick-place", "--backend", "kinematic", "--json", *frames]
    code = main([*base, "--margins", "15,10,5", "--out", str(tmp_path / "a")])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert json.loads(out)["margins"]["table_mm"] == 15.0
    code = main([*base, "--margins", "200,10,5", "--out", str(tmp_path / "b")])
    out, err = capsys.readouterr()
    assert code != 0 and "200 mm" in err + out
    svg = tmp_path / "sq.svg"
    svg.write_text(
        '<svg xmlns="http://www.w3.org/2000/svg" width="100" height="100">'
        '<path d="M10 10 L90 10 L90 90 Z" fill="none" stroke="black"/></svg>'
    )
    draw = ["draw", str(svg), "--backend", "kinematic", "--json", "--margins", "12,10,6"]
    code = main([*draw, "--out", str(tmp_path / "c")])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert json.loads(out)["margins"] == {
        "table_mm": 12.0,
        "obstacle_mm": 10.0,
        "self_mm": 6.0,
        "touch_mm": -1.0,
    }
    plan = json.loads((tmp_path / "c" / "plan.json").read_text())
    assert plan["margins"]["self_mm"] == 6.0  # --resume keeps them


def _board(z: float, x: float = -0.45, y: float = 0.25):
    """A 20 x 20 cm shelf board, 2 cm thick, centred over (x, y) at height ``z``."""
    from urctl.collision import Box, Scene

    return Scene(obstacles=(Box(center=(x, y, z), size=(0.2, 0.2, 0.02)),))


def test_an_approach_under_a_shelf_is_lowered_to_the_highest_clear_height_and_said():
    """A board 0.46 m over the pick: at the 0.15 m approach the wrist is inside it, so the
    pick's approach comes down to the highest clear height of ``APPROACH_HEIGHTS_M``; the
    place keeps its 0.15 m. The run takes those frames and the report says why."""
    from urctl.control.loop import Controller, ControllerConfig
    from urctl.tasks.pick_place import APPROACH_HEIGHTS_M, choose_approach

    scene = _board(0.46)
    task = PickPlaceTask(start=START, target=TARGET, home=HOME)
    rep = run_pick_place(
        KinematicRobot(UR5, q0=HOME),
        task,
        "ik",
        ControlParams(TOL_P, TOL_R),
        options=PickPlaceOptions(scene=scene),
    )
    assert rep.success, rep.message
    up_pick, up_place = rep.approach
    assert up_place == 0.15 and up_pick in APPROACH_HEIGHTS_M
    assert rep.approach_notes == [
        f"approach above the start lowered to {up_pick:.2f} m: at 0.15 m wrist_2_link is "
        "19.1 mm into obstacle 1 (box at [-0.45, 0.25, 0.46])"
    ]
    # the run went to the lowered frame: the arm passed (blended) above the pick at that
    # height, not 0.15 m
    assert rep.to_dict()["approach_m"] == {"pick": up_pick, "place": 0.15}
    # every higher height is really blocked (checked again, one at a time)
    config = ControllerConfig(tool=GRIPPER, scene=scene)
    ctl = Controller(KinematicRobot(UR5, q0=HOME, tool=GRIPPER), "ik", config=config)
    for h in [0.15, *[h for h in APPROACH_HEIGHTS_M if h > up_pick]]:
        with pytest.raises(SafetyError):
            choose_approach(PickPlaceTask(START, TARGET, HOME, approach=(h, 0.15)), ctl)
    choose_approach(PickPlaceTask(START, TARGET, HOME, approach=(up_pick, 0.15)), ctl)


def test_without_the_lowered_approach_the_task_under_a_shelf_fails():
    """The asked height alone (``approach`` given) is refused, before any motion."""
    robot = SpyRobot(UR5, q0=HOME)
    task = PickPlaceTask(start=START, target=TARGET, home=HOME, approach=(0.15, 0.15))
    with pytest.raises(SafetyError) as exc:
        run_pick_place(robot, task, "ik", options=PickPlaceOptions(scene=_board(0.46)))
    assert str(exc.value) == (
        "start frame: the straight approach from 0.15 m above is not clear (wrist_2_link is "
        "19.1 mm into obstacle 1 (box at [-0.45, 0.25, 0.46])); move the start frame (--start) "
        "or the obstacle (--scene), or set another approach height with --z-offset"
    )
    assert robot.servo_calls == 0 and robot.events() == []


def test_a_held_cube_counts_on_the_place_side():
    """The place's approach is checked with the cube in the gripper: a 5 mm ball 32 mm beside
    the target, at the cube's height, is 17 mm from the empty fingers (clear of the 10 mm
    margin) but 7 mm from the held cube's face, so the target's side is refused before any
    motion, naming the held object; the same approach without the cube is clear."""
    from urctl.collision import Scene, Sphere
    from urctl.control.loop import Controller, ControllerConfig
    from urctl.tasks.pick_place import _approach_blocked

    c = TARGET[:3, 3] + np.array([0.0, 0.032, 0.0])
    scene = Scene(obstacles=(Sphere(center=tuple(c), radius=0.005),))
    config = ControllerConfig(tool=GRIPPER, scene=scene)
    robot = SpyRobot(UR5, q0=HOME, tool=GRIPPER)
    task = PickPlaceTask(start=START, target=TARGET, home=HOME)
    with pytest.raises(SafetyError) as exc:
        run_pick_place(robot, task, "ik", options=PickPlaceOptions(scene=scene))
    msg = str(exc.value)
    assert msg.startswith(
        "target frame: no straight approach from above is clear at any height from 0.15 m "
        "down to 0.05 m (at 0.15 m the held object comes within 8.9 mm of obstacle 1 "
        "(sphere at [-0.4, -0.268, 0.02])"
    ), msg
    assert robot.servo_calls == 0 and robot.events() == []
    empty = Controller(KinematicRobot(UR5, q0=HOME, tool=GRIPPER), "ik", config=config)
    assert _approach_blocked(task, empty, TARGET, 0.15, "target") is None


def test_no_clear_approach_at_any_height_is_refused_naming_the_options():
    """A board 0.35 m over the pick blocks every height from 0.15 m down to 0.05 m (the
    grasp itself is clear): refused before any motion, both ends' reasons named."""
    robot = SpyRobot(UR5, q0=HOME)
    task = PickPlaceTask(start=START, target=TARGET, home=HOME)
    with pytest.raises(SafetyError) as exc:
        run_pick_place(robot, task, "ik", options=PickPlaceOptions(scene=_board(0.35)))
    assert str(exc.value) == (
        "start frame: no straight approach from above is clear at any height from 0.15 m down "
        "to 0.05 m (at 0.15 m wrist_3_link is 43.0 mm into obstacle 1 (box at [-0.45, 0.25, "
        "0.35]); at 0.05 m wrist_2_link is 29.1 mm into obstacle 1 (box at [-0.45, 0.25, "
        "0.35])); move the start frame (--start) or the obstacle (--scene)"
    )
    assert robot.servo_calls == 0 and robot.events() == []


def test_an_approach_frame_out_of_reach_is_lowered():
    """Reachable itself, but its approach frame 0.45 m higher is not: the approach comes down
    to a reachable height, and the note says the 0.45 m frame was out of reach."""
    start = _frame(-0.70, 0.25, 0.05)
    task = PickPlaceTask(start=start, target=TARGET, home=HOME, z_offset=0.45)
    rep = run_pick_place(KinematicRobot(UR5, q0=HOME), task, "ik", ControlParams(TOL_P, TOL_R))
    assert rep.success, rep.message
    assert rep.approach[0] < 0.45 and rep.approach[1] == 0.45
    assert len(rep.approach_notes) == 1
    assert "at 0.45 m start + z_offset frame is out of reach" in rep.approach_notes[0]
