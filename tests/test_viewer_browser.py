"""The viewer in headless Chromium: the robot is drawn, poses and live updates reach the page.

Needs Debian's chromium (``scripts/install_browser.sh``), playwright (``urctl[dev]``) and
viser (``urctl[viewer]``). One browser page is shared by the tests in this module (the
first software-rendered frame costs seconds); each test opens its own tabs where it closes
them, so the order does not matter. Under pytest-xdist use ``--dist loadgroup`` to keep
them on one worker.

Set ``URCTL_SAVE_SCREENSHOT=docs/viewer.png`` to save the README screenshot.
"""

from __future__ import annotations

import io
import itertools
import math
import os
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from urctl.models import model
from urctl.viewer.screenshot import CHROMIUM, chromium_available

try:  # keep this module's tests on one xdist worker (they share one browser)
    import xdist  # noqa: F401

    _group = [pytest.mark.xdist_group("viewer_browser")]
except ImportError:
    _group = []

pytestmark = [
    *_group,
    pytest.mark.browser,
    pytest.mark.skipif(
        not chromium_available(), reason=f"{CHROMIUM} missing: run scripts/install_browser.sh"
    ),
]
pytest.importorskip("viser", reason="viser not installed (pip install 'urctl[viewer]')")
pytest.importorskip("playwright", reason="playwright not installed (pip install 'urctl[dev]')")
PIL_Image = pytest.importorskip("PIL.Image", reason="Pillow not installed (comes with viser)")

#: Size of the browser window (px).
WIDTH, HEIGHT = 1000, 600
#: The 3D view without the GUI panel on the right (x from 0 to this fraction of the width).
SCENE_FRACTION = 0.72
#: A pixel "changed" when a channel differs by more than this (0-255); swiftshader renders
#: the same scene bit-identically, so this only has to reject antialiasing noise.
PIXEL_DELTA = 24
#: The robot covers at least this fraction of the 3D view at the home pose (measured ~4 %).
MIN_ROBOT_FRACTION = 0.01
#: A pose change moves at least this fraction of the view's pixels (measured ~2-4 %).
MIN_CHANGE_FRACTION = 0.004
#: update() never waits on the network or the browser: at most SLOW_CALL_SHARE of its calls
#: may take over SLOW_CALL_S. A call costs ~10-50 us; CPython threads share the GIL, so a
#: call can wait behind the viewer's, viser's and playwright's threads for a switch interval
#: (5 ms), and a loaded 2-core machine preempts a few calls for longer (one took 0.27 s);
#: a call that waited on the network would be slow nearly every time. The timings themselves
#: are measured in benchmarks/viewer.py, not asserted here.
SLOW_CALL_S = 0.020
SLOW_CALL_SHARE = 0.05
#: How long a new tab may take to show the viewer's canvas and status (s): software WebGL on a
#: loaded 2-core machine drew the first scene after 24.5 s, and a second tab missed 20 s.
PAGE_TIMEOUT_S = 90.0
#: Screenshots taken while the live loop runs, and the most time spent on them (s).
LIVE_SHOTS = 4
LIVE_TIMEOUT_S = 12.0
#: How long a pushed state may take to show up in the page (s).
SHOW_TIMEOUT_S = 5.0

Q_HOME = model("ur5").home
Q_OTHER = np.array([0.9, -1.0, 1.9, -2.4, -1.2, 0.4])


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _pixels(png: bytes) -> np.ndarray:
    img = np.asarray(PIL_Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)
    return img[:, : int(img.shape[1] * SCENE_FRACTION)]


def _changed_fraction(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.mean(np.max(np.abs(a - b), axis=-1) > PIXEL_DELTA))


@pytest.fixture(scope="module")
def session():
    from urctl.viewer import Look, Viewer
    from urctl.viewer.screenshot import launch_browser, open_viewer_page

    t0 = time.monotonic()
    # no shadows or environment map: software WebGL needs ~10 s for their first frame
    viewer = Viewer(
        model("ur5"), port=_free_port(), q=Q_HOME, look=Look(shadows=False, environment_map=False)
    )
    try:
        with launch_browser() as browser:
            page = open_viewer_page(browser, viewer.url, WIDTH, HEIGHT, PAGE_TIMEOUT_S)
            print(f"\nscene drawn {time.monotonic() - t0:.1f} s after the viewer started")
            yield viewer, browser, page
    finally:
        viewer.close()


def _shot(page) -> np.ndarray:
    return _pixels(page.screenshot())


def _wait_for_change(page, before: np.ndarray, min_fraction: float = MIN_CHANGE_FRACTION):
    """Screenshot until the view differs from ``before``; returns (image, seconds waited)."""
    t0 = time.monotonic()
    while True:
        img = _shot(page)
        if _changed_fraction(img, before) >= min_fraction:
            return img, time.monotonic() - t0
        assert time.monotonic() - t0 < SHOW_TIMEOUT_S, "the page did not change"
        time.sleep(0.05)


def test_robot_is_drawn(session):
    from urctl.viewer.screenshot import wait_until_stable

    viewer, _, page = session
    with_robot = _pixels(wait_until_stable(page))
    # not a blank canvas: many distinct colours and real contrast
    assert with_robot.std() > 10
    assert len(np.unique(with_robot.reshape(-1, 3)[::7], axis=0)) > 200
    viewer.set_robot_visible(False)
    without_robot, _ = _wait_for_change(page, with_robot, MIN_ROBOT_FRACTION)
    robot_fraction = _changed_fraction(with_robot, without_robot)
    viewer.set_robot_visible(True)
    back, _ = _wait_for_change(page, without_robot, MIN_ROBOT_FRACTION)
    print(f"robot covers {100 * robot_fraction:.1f} % of the 3D view")
    assert robot_fraction >= MIN_ROBOT_FRACTION
    assert _changed_fraction(back, with_robot) < 0.2 * robot_fraction  # the same picture again
    out = os.environ.get("URCTL_SAVE_SCREENSHOT")
    if out:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_bytes(wait_until_stable(page))


def test_pose_change_changes_the_image(session):
    viewer, _, page = session
    before = _shot(page)
    t0 = time.monotonic()
    viewer.update(Q_OTHER, t=1.0)
    after, _waited = _wait_for_change(page, before)
    print(f"pose change visible after {time.monotonic() - t0:.2f} s")
    assert _changed_fraction(before, after) >= MIN_CHANGE_FRACTION
    page.wait_for_selector("text=t = 1.000 s", timeout=SHOW_TIMEOUT_S * 1000)
    viewer.update(Q_HOME, t=2.0)
    home, _ = _wait_for_change(page, after)
    assert _changed_fraction(home, before) < _changed_fraction(after, before)


def test_live_updates_from_a_control_loop_reach_the_page(session):
    """A 500 Hz loop streams joint angles; the page keeps changing; the loop is never slowed.

    The loop runs until the page has been photographed :data:`LIVE_SHOTS` times (software
    rendering on a loaded machine can take a second per screenshot).
    """
    viewer, _, page = session
    period = 0.002
    call_s: list[float] = []
    stop = threading.Event()
    loop_time = [0.0]

    def control_loop() -> None:
        start = time.monotonic()
        k = 0
        while not stop.is_set():
            t = k * period
            q = Q_HOME + np.array(
                [0.8 * math.sin(2 * t), 0.4 * math.sin(3 * t), 0.5 * math.sin(t), 0, 0.6 * t, 0]
            )
            a = time.perf_counter()
            viewer.update(q, t)
            if k % 50 == 0:
                viewer.add_trace_points(
                    [[0.45 * math.cos(t), 0.45 * math.sin(t) - 0.2, 0.002]], new_stroke=(k == 0)
                )
            call_s.append(time.perf_counter() - a)
            k += 1
            time.sleep(max(0.0, start + k * period - time.monotonic()))
        loop_time[0] = time.monotonic() - start

    frames0 = viewer.frames_pushed
    worker = threading.Thread(target=control_loop)
    worker.start()
    shots = []
    t0 = time.monotonic()
    try:
        time.sleep(0.3)
        while len(shots) < LIVE_SHOTS and time.monotonic() - t0 < LIVE_TIMEOUT_S:
            shots.append(_shot(page))
            time.sleep(0.25)
    finally:
        stop.set()
        worker.join()
    n = len(call_s)
    calls = np.asarray(call_s)
    pushed = viewer.frames_pushed - frames0
    changes = [_changed_fraction(a, b) for a, b in itertools.pairwise(shots)]
    distinct = sum(c >= MIN_CHANGE_FRACTION for c in changes)
    print(
        f"{len(shots)} screenshots, {distinct} changes between consecutive ones; "
        f"loop {n} steps in {loop_time[0]:.2f} s (nominal {n * period:.2f}); "
        f"update() p50 {np.median(calls) * 1e6:.0f} us, "
        f"p99 {np.percentile(calls, 99) * 1e6:.0f} us, "
        f"max {calls.max() * 1e6:.0f} us; {pushed} states pushed ({pushed / loop_time[0]:.0f} Hz)"
    )
    assert len(shots) >= 3
    assert distinct >= len(shots) - 2  # (almost) every screenshot shows a new pose
    assert np.mean(calls > SLOW_CALL_S) <= SLOW_CALL_SHARE
    assert pushed < 1.5 * 30 * loop_time[0] + 5  # display rate, not control rate


def test_closing_the_tab_does_not_stop_or_slow_the_caller(session):
    from urctl.viewer.screenshot import open_viewer_page

    viewer, browser, _ = session
    page = open_viewer_page(browser, viewer.url, WIDTH, HEIGHT, PAGE_TIMEOUT_S, wait_drawn=False)
    page.close()
    frames0 = viewer.frames_pushed
    n, period = 500, 0.002
    start = time.monotonic()
    call_s = np.zeros(n)
    for k in range(n):
        a = time.perf_counter()
        viewer.update(Q_HOME + 0.001 * k, k * period)
        call_s[k] = time.perf_counter() - a
        time.sleep(max(0.0, start + (k + 1) * period - time.monotonic()))
    elapsed = time.monotonic() - start
    time.sleep(0.1)
    worst = call_s.max()
    print(f"after closing the tab: {n} updates in {elapsed:.2f} s, worst call {worst * 1e6:.0f} us")
    assert np.mean(call_s > SLOW_CALL_S) <= SLOW_CALL_SHARE
    assert viewer.frames_pushed > frames0  # the display thread keeps going
    # a new tab sees the latest state
    page2 = open_viewer_page(browser, viewer.url, WIDTH, HEIGHT, PAGE_TIMEOUT_S, wait_drawn=False)
    assert page2.locator("text=t = 0.998 s").count() == 1
    page2.close()


def test_live_updates_during_a_sim_run_reach_the_page(session):
    """A real controller run on the MuJoCo backend streams into the viewer; the page follows."""
    pytest.importorskip("mujoco", reason="MuJoCo not installed (urctl[sim])")
    from urctl.backends import make_backend
    from urctl.control.loop import Controller, ControllerConfig
    from urctl.kinematics.fk import fk

    viewer, browser, _ = session
    from urctl.viewer.screenshot import open_viewer_page

    page = open_viewer_page(browser, viewer.url, WIDTH, HEIGHT, PAGE_TIMEOUT_S)
    m = viewer.model
    q_goal = np.array([0.9, -1.0, 1.9, -2.4, -1.2, 0.4])

    def run(observer) -> tuple[float, bool]:
        """One sim move Q_HOME -> q_goal; returns (wall seconds, converged)."""
        robot = make_backend("sim", m, q0=Q_HOME)
        wall0 = time.monotonic()

        def obs(t, q, qc, pe, re):
            observer(q, t)

        try:
            res = Controller(robot, "ik", config=ControllerConfig(observer=obs)).move_to(
                fk(m, q_goal)
            )
        finally:
            robot.close()
        return time.monotonic() - wall0, res.converged

    # (what the viewer costs a run in wall time is measured in benchmarks/viewer.py; a timing
    # comparison here failed on a loaded machine). Mid-run: the run's observer holds the loop
    # at two robot times until the page has shown a new pose (a deterministic stand-in for
    # "look while it moves")
    viewer.update(Q_HOME, 0.0)
    before, _ = _wait_for_change(page, _shot(page), 0.0)
    checkpoints = [0.3, 0.6]  # robot seconds into the ~1 s move
    reached = [threading.Event() for _ in checkpoints]
    release = [threading.Event() for _ in checkpoints]

    def observer(q, t):
        viewer.update(q, t)
        for i, tc in enumerate(checkpoints):
            if t >= tc and not reached[i].is_set():
                reached[i].set()
                release[i].wait(timeout=SHOW_TIMEOUT_S * 3)

    result: list[tuple[float, bool]] = []
    worker = threading.Thread(target=lambda: result.append(run(observer)))
    frames0 = viewer.frames_pushed
    worker.start()
    shots = [before]
    try:
        for i in range(len(checkpoints)):
            assert reached[i].wait(timeout=30), "the sim run did not reach its checkpoint"
            img, _ = _wait_for_change(page, shots[-1])
            shots.append(img)
            release[i].set()
    finally:
        for ev in release:
            ev.set()
        worker.join()
    final, _ = _wait_for_change(page, shots[-1])
    print(
        f"sim run: mid-run poses at t = {checkpoints} s reached the page; "
        f"{viewer.frames_pushed - frames0} states pushed"
    )
    assert result[0][1]
    assert _changed_fraction(before, final) >= MIN_CHANGE_FRACTION
    page.close()


def test_gui_slider_and_move_button_drive_the_robot(session):
    """Typing a joint angle in the panel moves the robot; "Move" takes it back to the goal."""
    from urctl.kinematics.fk import fk

    viewer, _, page = session
    viewer.update(Q_HOME, 0.0)
    viewer.set_goal(fk(viewer.model, Q_HOME))
    time.sleep(0.3)  # the sliders follow the robot at ~10 Hz
    before = _shot(page)
    boxes = page.locator("input[type=text]:visible")  # the six joint boxes, in joint order
    assert boxes.count() == 6
    boxes.nth(0).fill("45")
    boxes.nth(0).press("Enter")
    deadline = time.monotonic() + SHOW_TIMEOUT_S
    while abs(viewer.q[0] - math.radians(45)) > 1e-9:
        assert time.monotonic() < deadline, "the slider did not move the robot"
        time.sleep(0.05)
    _wait_for_change(page, before)
    page.get_by_role("button", name="Move").click()  # default: nearest IK solution, animated
    deadline = time.monotonic() + SHOW_TIMEOUT_S
    while not np.allclose(fk(viewer.model, viewer.q), fk(viewer.model, Q_HOME), atol=1e-6):
        assert time.monotonic() < deadline, "Move did not take the robot to the goal"
        time.sleep(0.05)
    np.testing.assert_allclose(viewer.q, Q_HOME, atol=1e-6)  # the nearest of the 8 solutions
