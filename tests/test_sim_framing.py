"""The video camera that frames the work (``--camera auto``): the pick point, the place point
(or the paper) and the TCP are inside the picture in every frame of a run's video.

The check projects the points itself: a pinhole from the free camera's pose (its position,
forward and up as MuJoCo's scene reports them, written per frame to ``video.camera.json``)
and MuJoCo's ``fovy``. That projection is first checked against MuJoCo's own pixels: small
spheres rendered at known points land where it says.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo is first imported
pytest.importorskip("mujoco")
imageio = pytest.importorskip("imageio.v2")

from urctl import se3  # noqa: E402
from urctl.backends.framing import camera_axes, fit_camera, project  # noqa: E402
from urctl.cli.main import main  # noqa: E402

pytestmark = pytest.mark.sim

#: Rendered sphere centroids vs the projection (px): a sphere's picture is not centred on its
#: centre's projection under perspective (about 1 px at 1 m for a 1 cm sphere).
PIXEL_TOL = 2.5


def _pinhole(points, pos, forward, up, fovy_deg, width, height):
    """The test's own projection (independent of urctl's ``project``): pixel x right, y down."""
    f = np.asarray(forward, float)
    f = f / np.linalg.norm(f)
    u = np.asarray(up, float)
    u = u - (u @ f) * f
    u = u / np.linalg.norm(u)
    r = np.cross(f, u)
    focal = 0.5 * height / np.tan(np.radians(fovy_deg) / 2)
    d = np.atleast_2d(points) - np.asarray(pos, float)
    z = d @ f
    x = width / 2 + focal * (d @ r) / z
    y = height / 2 - focal * (d @ u) / z
    return np.column_stack([x, y]), z


def test_projection_matches_mujocos_pixels():
    import mujoco

    from urctl.backends.sim import SimRobot

    robot = SimRobot()
    m, d = robot.mj_model, robot.mj_data
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = (-0.2, 0.05, 0.25)
    cam.distance, cam.azimuth, cam.elevation = 1.3, 120.0, -40.0
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 0  # only the marker is drawn
    renderer = mujoco.Renderer(m, 480, 640)
    rng = np.random.default_rng(3)
    pts = rng.uniform([-0.6, -0.4, 0.0], [0.3, 0.4, 0.5], size=(8, 3))
    checked = 0
    try:
        for p in pts:
            renderer.update_scene(d, camera=cam, scene_option=opt)
            sc = renderer.scene
            g = sc.geoms[sc.ngeom]
            rgba = np.array([1, 0, 0, 1], np.float32)
            mujoco.mjv_initGeom(
                g, mujoco.mjtGeom.mjGEOM_SPHERE, np.array([0.008, 0, 0]), p, np.eye(3).ravel(), rgba
            )
            sc.ngeom += 1
            img = renderer.render()
            ys, xs = np.nonzero((img[..., 0] > 200) & (img[..., 1] < 80))
            pos = 0.5 * (np.asarray(sc.camera[0].pos) + np.asarray(sc.camera[1].pos))
            mine, _ = _pinhole(p, pos, sc.camera[0].forward, sc.camera[0].up, 45.0, 640, 480)
            theirs = project(p, pos, sc.camera[0].forward, sc.camera[0].up, 45.0, 640, 480)
            assert np.allclose(mine, theirs, atol=1e-6)
            inside = 0 <= mine[0, 0] < 640 and 0 <= mine[0, 1] < 480
            assert inside == (len(xs) > 0)
            if len(xs):
                assert abs(xs.mean() - mine[0, 0]) < PIXEL_TOL
                assert abs(ys.mean() - mine[0, 1]) < PIXEL_TOL
                checked += 1
            # MuJoCo's free camera sits at lookat - distance * forward (our camera_axes)
            f, _, _ = camera_axes(cam.azimuth, cam.elevation)
            assert np.allclose(pos, np.asarray(cam.lookat) - cam.distance * f, atol=1e-5)
    finally:
        renderer.close()
        robot.close()
    assert checked >= 4  # most of the points are in view and were compared


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    az=st.floats(0, 360),
    el=st.floats(-89, -5),
    aspect=st.sampled_from([4 / 3, 16 / 9, 1.0]),
)
def test_fit_keeps_every_point_inside_with_its_margin(seed, az, el, aspect):
    pts = np.random.default_rng(seed).uniform(-1.0, 1.0, size=(30, 3))
    margin = 0.06
    pose = fit_camera(pts, az, el, 45.0, aspect, margin=margin)
    f, u, _ = camera_axes(az, el)
    h = 480
    w = round(h * aspect)
    px, z = _pinhole(pts, pose.position(), f, u, 45.0, w, h)
    assert np.all(z > 0)
    # inside, with the margin kept (to rounding: 1e-6 of the half-image)
    assert np.all(np.abs(px[:, 0] / (w / 2) - 1) <= 1 - margin + 1e-6)
    assert np.all(np.abs(px[:, 1] / (h / 2) - 1) <= 1 - margin + 1e-6)
    # the nearest such camera: some point touches an edge of the margin (or the near limit)
    edge = max(np.abs(px[:, 0] / (w / 2) - 1).max(), np.abs(px[:, 1] / (h / 2) - 1).max())
    assert edge >= 1 - margin - 1e-6 or z.min() <= 0.3 + 1e-6


def _frames_in_view(out: Path, points_base) -> tuple[int, np.ndarray]:
    """The video's frame count and, for every frame, the pixel positions of the given
    points (base = world here: the CLI's base is at the world origin) and of the TCP."""
    track = json.loads((out / "video.camera.json").read_text())
    reader = imageio.get_reader(str(out / "video.mp4"))
    n = sum(1 for _ in reader)
    reader.close()
    w, h, fovy = track["width"], track["height"], track["fovy_deg"]
    assert len(track["frames"]) == n
    all_px = []
    for fr in track["frames"]:
        pts = np.vstack([np.asarray(points_base, float), fr["tcp"]])
        px, z = _pinhole(pts, fr["pos"], fr["forward"], fr["up"], fovy, w, h)
        assert np.all(z > 0)
        all_px.append(px)
    return n, np.array(all_px)


def _assert_inside(px: np.ndarray, w: int = 640, h: int = 480) -> None:
    x, y = px[..., 0], px[..., 1]
    bad = ~((x >= 0) & (x < w) & (y >= 0) & (y < h))
    assert not bad.any(), f"{bad.sum()} point-frames outside the picture: {px[bad][:5]}"


@pytest.mark.slow
def test_auto_camera_keeps_a_move_around_a_box_in_view(tmp_path, capsys):
    scene = tmp_path / "box.toml"
    scene.write_text(
        '[[obstacles]]\ntype = "box"\ncenter = [-0.45, 0.08, 0.15]\nsize = [0.3, 0.04, 0.3]\n'
    )
    out = tmp_path / "move"
    goal = (-0.45, 0.30, 0.10)
    code = main(
        ["move", "--to=-0.45,0.30,0.10,3.14159,0,0", "--method", "ik", "--scene", str(scene),
         "--video", "--camera", "auto", "--out", str(out)]
    )  # fmt: skip
    assert code == 0, capsys.readouterr().err
    start_tcp = (-0.48693, -0.10915, 0.43186)  # UR5 home, tool0 (no tool)
    n, px = _frames_in_view(
        out, [start_tcp, goal, *_box_corners((-0.45, 0.08, 0.15), (0.3, 0.04, 0.3))]
    )
    assert n > 10
    _assert_inside(px)


def _box_corners(c, size):
    c, half = np.asarray(c), np.asarray(size) / 2
    return [c + half * np.array(s) for s in np.ndindex(2, 2, 2) for s in [np.array(s) * 2 - 1]]


@pytest.mark.slow
def test_auto_camera_keeps_a_pick_place_across_the_base_in_view(tmp_path, capsys):
    out = tmp_path / "pp"
    pick, place = (-0.45, 0.25, 0.02), (0.40, 0.30, 0.02)
    code = main(
        ["pick-place", "--start", "-0.45,0.25,0.02,3.14159,0,0",
         "--target", "0.40,0.30,0.02,3.14159,0,0", "--method", "ik", "--video", "--out", str(out)]
    )  # fmt: skip
    assert code == 0, capsys.readouterr().err
    n, px = _frames_in_view(out, [pick, place])
    assert n > 30
    _assert_inside(px)
    # the two task points are apart in the picture (a view along the line would stack them)
    assert np.linalg.norm(px[:, 0] - px[:, 1], axis=1).min() > 100


@pytest.mark.slow
def test_auto_camera_keeps_a_drawing_and_its_paper_in_view(tmp_path, capsys):
    out = tmp_path / "draw"
    svg = tmp_path / "c.svg"
    svg.write_text(
        '<svg xmlns="http://www.w3.org/2000/svg" width="60mm" height="60mm" viewBox="0 0 60 60">'
        '<circle cx="30" cy="30" r="20" fill="none" stroke="black"/></svg>'
    )
    code = main(
        ["draw", str(svg), "--paper", "a5", "--method", "ik", "--video", "--out", str(out)]
    )  # fmt: skip
    assert code == 0, capsys.readouterr().err
    rep = json.loads((out / "report.json").read_text())
    assert rep["success"]
    # the sheet's corners: centred 0.5 m in front of the base by default (see urctl draw)
    from urctl.se3 import pose_from_vector
    from urctl.tasks.draw import T_base_paper_from_tcp
    from urctl.tasks.draw.session import default_corner

    T = T_base_paper_from_tcp(pose_from_vector(default_corner((148.0, 210.0))))
    corners = [(T @ [x, y, 0, 1])[:3] for x in (0, 0.148) for y in (0, 0.21)]
    n, px = _frames_in_view(out, corners)
    assert n > 10
    _assert_inside(px)


@pytest.mark.parametrize("view", ["auto", "front", "side", "top", "iso"])
def test_every_view_frames_the_task_points(tmp_path, view):
    from urctl.backends.base import GRIPPER, Framing, Video
    from urctl.backends.sim import SimRobot

    pick, place = (-0.45, 0.25, 0.02), (0.40, 0.30, 0.02)
    robot = SimRobot(tool=GRIPPER)
    try:
        robot.start_video(
            tmp_path / "v.mp4",
            Video(fps=10, width=320, height=240, camera=Framing.of(view, [pick, place])),
        )
        for _ in range(60):
            robot.servo(robot.q())
        robot.stop_video()
    finally:
        robot.close()
    track = json.loads((tmp_path / "v.camera.json").read_text())
    assert len(track["frames"]) >= 2
    elevation = {"front": -20.0, "side": -20.0, "top": -89.0, "iso": -35.0}
    if view in elevation:
        assert track["elevation"] == elevation[view]
    for fr in track["frames"]:
        px, z = _pinhole(
            np.vstack([pick, place, fr["tcp"]]), fr["pos"], fr["forward"], fr["up"], 45.0, 320, 240
        )
        assert np.all(z > 0)
        _assert_inside(px, 320, 240)


_CAMERA_SCENE = (
    '[[obstacles]]\ntype = "box"\ncenter = [-0.45, 0.08, 0.15]\nsize = [0.3, 0.04, 0.3]\n\n'
    '[[cameras]]\nname = "door"\neye = [-1.2, -0.9, 0.7]\ntarget = [-0.3, 0.1, 0.2]\n'
)


def test_an_unknown_camera_is_refused_before_the_run_naming_every_choice(tmp_path, capsys):
    scene = tmp_path / "cam.toml"
    scene.write_text(_CAMERA_SCENE)
    out = tmp_path / "move"
    code = main(
        ["move", "--to=-0.45,0.30,0.10,3.14159,0,0", "--backend", "kinematic", "--scene",
         str(scene), "--camera", "window", "--out", str(out)]
    )  # fmt: skip
    assert code == 2
    assert capsys.readouterr().err == (
        "urctl: error: unknown camera 'window'; choose auto, front, side, top, iso, overview "
        "(the simulation's fixed camera) or a [[cameras]] name of the --scene file (door)\n"
    )
    assert not out.exists()


@pytest.mark.slow
def test_a_named_scene_camera_records_the_video(tmp_path, capsys):
    """``--camera door`` films from the scene file's camera: the run's video has its frames,
    and no framing track (the camera stands still)."""
    scene = tmp_path / "cam.toml"
    scene.write_text(_CAMERA_SCENE)
    out = tmp_path / "move"
    code = main(
        ["move", "--to=-0.45,0.30,0.10,3.14159,0,0", "--method", "ik", "--scene", str(scene),
         "--video", "--camera", "door", "--out", str(out)]
    )  # fmt: skip
    assert code == 0, capsys.readouterr().err
    import imageio.v3 as iio

    frames = iio.imread(out / "video.mp4", index=None)
    assert frames.shape[0] > 10 and frames.shape[1:] == (480, 640, 3)
    assert not (out / "video.camera.json").exists()


def _near(frame: np.ndarray, xy: np.ndarray, ok, radius: int = 3) -> bool:
    """Whether a pixel within ``radius`` of ``xy`` passes ``ok(r, g, b)``."""
    x, y = (round(float(v)) for v in xy)
    h, w, _ = frame.shape
    patch = frame[
        max(0, y - radius) : min(h, y + radius + 1), max(0, x - radius) : min(w, x + radius + 1)
    ]
    rgb = patch.reshape(-1, 3).astype(int)
    return bool(any(ok(*p) for p in rgb))


def test_the_video_draws_the_planned_path_and_the_goal_frames(tmp_path):
    """The planned TCP path (orange) and a goal frame's axes (x red, y green, z blue) are
    drawn into the video where the camera sees them (projected with the frame's own camera
    from ``video.camera.json``); the background there is the table's beige or the grey floor,
    so only the drawing can give those colours."""
    from urctl.backends.base import Framing, Video
    from urctl.backends.sim import SimRobot

    path = np.array([[-0.60, 0.35, 0.08], [-0.60, -0.35, 0.08]])  # along base y, low
    goal = np.eye(4)
    goal[:3, :3] = se3.so3_exp([0.5, -0.7, 0.9])  # no axis along the line of sight
    goal[:3, 3] = (-0.35, 0.0, 0.12)
    robot = SimRobot()
    out = tmp_path / "v.mp4"
    try:
        framing = Framing.of("front", [path[0], path[1], goal[:3, 3]], [path], [goal])
        robot.start_video(out, Video(fps=30, width=640, height=480, camera=framing))
        for _ in range(40):
            robot.servo(robot.q())
        robot.stop_video()
    finally:
        robot.close()
    track = json.loads(out.with_suffix(".camera.json").read_text())
    fr = track["frames"][-1]
    import imageio.v3 as iio

    img = np.asarray(iio.imread(out, index=None)[-1])
    w, h, fovy = track["width"], track["height"], track["fovy_deg"]

    def px(p):
        return _pinhole(np.asarray(p, float), fr["pos"], fr["forward"], fr["up"], fovy, w, h)[0][0]

    def orange(r, g, b):
        return r > 170 and 70 < g < 190 and b < 90 and r - b > 120

    for s in (0.2, 0.35, 0.65, 0.8):  # along the path, away from the arm
        assert _near(img, px(path[0] + s * (path[1] - path[0])), orange), s
    tips = {
        "x": (goal[:3, 3] + 0.045 * goal[:3, 0], lambda r, g, b: r > 150 and g < 90 and b < 90),
        "y": (goal[:3, 3] + 0.045 * goal[:3, 1], lambda r, g, b: g > 120 and r < 100 and b < 100),
        "z": (goal[:3, 3] + 0.045 * goal[:3, 2], lambda r, g, b: b > 150 and r < 100 and g < 120),
    }
    origin = px(goal[:3, 3])
    for axis, (p, colour) in tips.items():
        assert np.linalg.norm(px(p) - origin) > 12, axis  # the axis is seen from the side
        assert _near(img, px(p), colour), axis
