"""Run plots (issue 5): error and joint plots are written as real PNG pictures."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from urctl.control.loop import MoveLog
from urctl.models import model

cv2 = pytest.importorskip("cv2")
pytest.importorskip("matplotlib")

from urctl.reports.plots import plot_errors, plot_joints  # noqa: E402

UR5 = model("ur5")


@dataclass
class FakeMove:
    name: str
    log: MoveLog = field(default_factory=MoveLog)


def _moves(n_moves=3, steps=200, dt=0.002):
    moves, t = [], 0.0
    for i in range(n_moves):
        m = FakeMove(f"wp{i}")
        for k in range(steps):
            m.log.t.append(t)
            q = np.full(6, 0.1 * i) + 0.5 * np.sin(np.linspace(0, 1, 6) + t)
            m.log.q_cmd.append(q)
            m.log.q_meas.append(q)
            m.log.position_error.append(0.1 * np.exp(-5 * k * dt))
            m.log.rotation_error.append(0.5 * np.exp(-5 * k * dt))
            t += dt
        moves.append(m)
    moves.append(FakeMove("empty"))  # a move without samples (the "home" waypoint) is skipped
    return moves


def _check_png(path, min_w=800, min_h=500):
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = cv2.imread(str(path))
    h, w = img.shape[:2]
    assert w >= min_w and h >= min_h
    # Something is drawn: a plot is not one flat colour (std of gray levels > 5 of 255).
    assert float(np.std(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY))) > 5.0


def test_error_plot_is_a_png_with_content(tmp_path):
    p = plot_errors(_moves(), tmp_path / "errors.png", "title", 1e-4, 1e-3)
    # 10 x 6 in at 110 dpi: 1100 x 660 px; constrained layout may trim a little.
    _check_png(p, 1000, 600)


def test_joint_plot_is_a_png_with_content(tmp_path):
    p = plot_joints(_moves(), tmp_path / "joints.png", "title", UR5.qd_max, 0.5)
    _check_png(p, 1000, 650)


def test_plots_of_a_run_that_never_moved_do_not_crash(tmp_path):
    # A run refused at its first waypoint has no samples at all.
    e = plot_errors([FakeMove("home")], tmp_path / "e.png", "t", 1e-4, 1e-3)
    j = plot_joints([], tmp_path / "j.png", "t", UR5.qd_max, 0.5)
    assert e.stat().st_size > 0 and j.stat().st_size > 0


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


@pytest.mark.parametrize("which", ["errors", "joints"])
def test_legends_do_not_cover_the_curves(which):
    import matplotlib.pyplot as plt

    from urctl.reports.plots import errors_figure, joints_figure

    moves = _moves(n_moves=9)  # as many waypoints as a pick-and-place
    fig, axes = (
        errors_figure(moves, "t", 1e-4, 1e-3)
        if which == "errors"
        else joints_figure(moves, "t", UR5.qd_max, 0.5)
    )
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    for ax in axes:
        leg = ax.get_legend()
        assert leg is not None
        # the legend box lies outside every plotting area (beside them)
        for other in axes:
            assert not _overlap(leg.get_window_extent(r), other.get_window_extent(r))
    plt.close(fig)


def test_joint_speed_limit_is_labelled_in_the_axis_unit():
    import matplotlib.pyplot as plt

    from urctl.reports.plots import joints_figure

    fig, (_, ax2) = joints_figure(_moves(), "t", UR5.qd_max, 0.5)
    assert "rad/s" in ax2.get_ylabel()
    labels = [t.get_text() for t in ax2.get_legend().get_texts()]
    lim = float(np.min(UR5.qd_max))
    assert f"joint speed limit {lim:.2f} rad/s" in labels[0]
    assert f"{0.5 * lim:.2f} rad/s" in labels[1]
    plt.close(fig)
