"""Time-parametrised motion: the trapezoid profile, synchronised joint trajectories and
Cartesian straight lines respect their speed and acceleration limits (checked by finite
differences), start and end exactly, and move every coordinate together."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from urctl import se3
from urctl.errors import InvalidInputError
from urctl.models import model
from urctl.trajectory import CartesianPath, JointTrajectory
from urctl.trajectory.profile import Trapezoid, synchronized_duration

UR5 = model("ur5")
H = 1e-3  # finite-difference step (s), about the control period

# Finite differences of a piecewise-quadratic profile: the first difference over one step is
# a mean speed, never above the peak; the second difference across a kink averages the two
# accelerations, never above the bound. So only round-off needs slack: positions are O(1)
# with ~1e-16 error, divided by H^2 = 1e-6 -> ~1e-9 relative. 1e-6 is a safe margin.
FD_SLACK = 1e-6

positive = st.floats(0.05, 20.0)
joints = arrays(np.float64, 6, elements=st.floats(-2 * np.pi, 2 * np.pi, allow_nan=False))
fractions = st.floats(0.05, 1.0)


def _grid(duration: float) -> np.ndarray:
    """Sample times every H s, but at most 3000 of them (slow profiles last ~30 s)."""
    n = min(3000, max(2, math.ceil(duration / H)))
    return np.linspace(0.0, duration, n + 1)


def _fd(x: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    dt = t[1] - t[0]
    v = np.diff(x, axis=0) / dt
    a = np.diff(x, n=2, axis=0) / (dt * dt)
    return v, a


# Zero, or >= 1 nm: below that the profile lasts ~1e-160 s and dt^2 underflows in the test.
distances = st.one_of(st.just(0.0), st.floats(1e-9, 10.0))


@given(distance=distances, vmax=positive, amax=positive)
def test_trapezoid_limits_and_ends(distance, vmax, amax):
    prof = Trapezoid(distance, vmax, amax)
    T = prof.duration
    assert prof.at(0.0) == (0.0, 0.0)
    assert prof.at(T) == (distance, 0.0)
    assert prof.at(T + 1.0) == (distance, 0.0) and prof.at(-1.0) == (0.0, 0.0)
    if distance == 0.0:
        assert T == 0.0
        return
    t = _grid(T)
    s = np.array([prof.at(x)[0] for x in t])
    sd = np.array([prof.at(x)[1] for x in t])
    v, a = _fd(s, t)
    assert np.all(np.diff(s) >= -1e-15)  # monotone up to round-off
    assert np.all(np.abs(v) <= vmax * (1 + FD_SLACK))
    assert np.all(np.abs(a) <= amax * (1 + FD_SLACK) + FD_SLACK)
    assert np.all(sd <= vmax * (1 + 1e-12)) and np.all(sd >= 0.0)
    # The returned speed is the derivative of the returned position: the mean speed over a
    # step differs from the mean of its end speeds by at most amax * dt / 4 (a kink inside
    # the step); plus round-off of positions / dt.
    mean_sd = 0.5 * (sd[:-1] + sd[1:])
    dt = t[1] - t[0]
    assert np.all(np.abs(v - mean_sd) <= amax * dt / 4 + 1e-9 * max(1.0, vmax) + 1e-12 / dt)


@given(distance=st.floats(1e-3, 10.0), vmax=positive, amax=positive)
def test_trapezoid_is_time_optimal(distance, vmax, amax):
    prof = Trapezoid(distance, vmax, amax)
    # Bang-bang bound: no motion under amax does `distance` faster than 2 sqrt(d / a), and
    # none under vmax faster than d / v; the trapezoid meets the larger of the two when the
    # other does not bind, and exceeds neither by more than its ramps d/v + v/a.
    lower = max(2.0 * math.sqrt(distance / amax), distance / vmax)
    # Closed-form durations: a few flops, 1e-12 relative.
    assert prof.duration >= lower * (1 - 1e-12)
    assert prof.duration == pytest.approx(
        2 * math.sqrt(distance / amax)
        if distance * amax <= vmax**2
        else distance / vmax + vmax / amax,
        rel=1e-12,
    )


def test_trapezoid_rejects_bad_limits():
    for args in ((1.0, 0.0, 1.0), (1.0, 1.0, -1.0), (-1.0, 1.0, 1.0), (math.inf, 1.0, 1.0)):
        with pytest.raises(InvalidInputError):
            Trapezoid(*args)


def test_synchronized_duration_is_the_slowest_axis():
    d = synchronized_duration([1.0, 0.1, -2.0], [1.0, 1.0, 4.0], [1.0, 1.0, 1.0])
    # Axis 0: triangle 2 s; axis 2: 2 m at a=1 -> triangle 2 sqrt(2) s; the slowest wins.
    assert d == pytest.approx(2 * math.sqrt(2.0), rel=1e-12)


@settings(max_examples=40)
@given(q0=joints, q1=joints, speed=fractions, accel=fractions)
def test_joint_trajectory_limits_ends_and_synchronisation(q0, q1, speed, accel):
    traj = JointTrajectory(UR5, q0, q1, speed=speed, accel=accel)
    np.testing.assert_array_equal(traj.sample(traj.duration)[0], q1)
    np.testing.assert_array_equal(traj.sample(traj.duration)[1], np.zeros(6))
    np.testing.assert_array_equal(traj.sample(0.0)[1], np.zeros(6))
    if traj.duration == 0.0:
        # Only a negligible move (<= 1e-12 rad per joint) takes no time; it is at the goal.
        assert np.all(np.abs(q1 - q0) <= 1e-12)
        return
    np.testing.assert_array_equal(traj.sample(0.0)[0], q0)
    t = _grid(traj.duration)
    q = np.array([traj.sample(x)[0] for x in t])
    v, a = _fd(q, t)
    assert np.all(np.abs(v) <= speed * UR5.qd_max * (1 + FD_SLACK))
    assert np.all(np.abs(a) <= accel * UR5.qdd_max * (1 + FD_SLACK) + FD_SLACK)
    # Synchronised: every moving joint has done the same fraction of its way at all times
    # (one path parameter; 1e-9 is round-off of (q - q0) / delta for |delta| >= 1e-3).
    delta = q1 - q0
    moving = np.abs(delta) >= 1e-3
    if moving.any():
        frac = (q[:, moving] - q0[moving]) / delta[moving]
        assert np.all(np.ptp(frac, axis=1) <= 1e-9)
    # Time-optimal for a straight joint line: some joint reaches its speed or its
    # acceleration limit (the one that sets the duration).
    if np.abs(delta).max() >= 1e-3:  # (below, FD of positions is all round-off)
        peak_v = np.max(np.abs(v) / (speed * UR5.qd_max))
        peak_a = np.max(np.abs(a) / (accel * UR5.qdd_max))
        # FD on a grid of <= 3000 steps undershoots a peak by < 2 %.
        assert max(peak_v, peak_a) >= 0.98


def test_joint_trajectory_validates_input():
    q = np.zeros(6)
    for kwargs in ({"speed": 0.0}, {"speed": 1.5}, {"accel": -1.0}):
        with pytest.raises(InvalidInputError):
            JointTrajectory(UR5, q, q, **kwargs)
    with pytest.raises(InvalidInputError):
        JointTrajectory(UR5, np.zeros(5), q)


unit = st.floats(-1.0, 1.0)


@st.composite
def poses(draw):
    p = draw(arrays(np.float64, 3, elements=st.floats(-1.0, 1.0)))
    axis = draw(arrays(np.float64, 3, elements=unit))
    n = np.linalg.norm(axis)
    axis = axis / n if n > 1e-3 else np.array([0.0, 0.0, 1.0])
    angle = draw(st.floats(0.0, math.pi - 1e-3))
    return se3.pose_from_vector(np.r_[p, axis * angle])


@settings(max_examples=40)
@given(
    Ta=poses(),
    Tb=poses(),
    speed=st.floats(0.05, 1.0),
    wspeed=st.floats(0.2, 3.0),
    accel=st.floats(0.5, 4.0),
    waccel=st.floats(1.0, 8.0),
)
def test_cartesian_path_limits_ends_and_straightness(Ta, Tb, speed, wspeed, accel, waccel):
    path = CartesianPath(
        Ta, Tb, speed=speed, angular_speed=wspeed, accel=accel, angular_accel=waccel
    )
    T_start, tw0 = path.sample(0.0)
    T_end, tw1 = path.sample(path.duration)
    np.testing.assert_array_equal(T_end, Tb)
    np.testing.assert_array_equal(tw0, np.zeros(6))
    np.testing.assert_array_equal(tw1, np.zeros(6))
    if path.duration == 0.0:
        # Only a negligible motion (<= 1e-12 m and rad) takes no time; it is at the end.
        assert path.length_m <= 1e-12 and path.angle_rad <= 1e-12
        return
    np.testing.assert_array_equal(T_start, Ta)
    t = _grid(path.duration)
    Ts = np.array([path.sample(x)[0] for x in t])
    p = Ts[:, :3, 3]
    v, a = _fd(p, t)
    assert np.all(np.linalg.norm(v, axis=1) <= speed * (1 + FD_SLACK))
    assert np.all(np.linalg.norm(a, axis=1) <= accel * (1 + FD_SLACK) + FD_SLACK)
    # Orientation: angle turned per step over the step, and its second difference.
    rel = np.einsum("nji,njk->nik", Ts[:-1, :3, :3], Ts[1:, :3, :3])
    w = np.linalg.norm(se3.so3_log(rel), axis=1) / (t[1] - t[0])
    assert np.all(w <= wspeed * (1 + 1e-6))  # so3_log of a tiny rotation: 1e-6 relative
    # Straight: every position lies on the segment from start to end.
    d = Tb[:3, 3] - Ta[:3, 3]
    if np.linalg.norm(d) > 1e-6:
        u = d / np.linalg.norm(d)
        off = (p - Ta[:3, 3]) - ((p - Ta[:3, 3]) @ u)[:, None] * u
        assert np.all(np.linalg.norm(off, axis=1) <= 1e-12)  # round-off of s * dp
    # Geodesic: one fixed rotation axis (in the start frame) for the whole motion.
    r = se3.so3_log(np.einsum("ji,njk->nik", Ta[:3, :3], Ts[:, :3, :3]))
    if path.angle_rad > 1e-3:
        cross = np.cross(r, path.dr)
        assert np.all(np.linalg.norm(cross, axis=1) <= 1e-9 * max(1.0, path.angle_rad))


@settings(max_examples=30)
@given(Ta=poses(), Tb=poses(), frac=st.floats(0.05, 0.95))
def test_cartesian_path_twist_is_the_body_velocity(Ta, Tb, frac):
    path = CartesianPath(Ta, Tb)
    if path.duration == 0.0:
        return
    t = frac * path.duration
    T, twist = path.sample(t)
    h = 1e-6
    T2, _ = path.sample(t + h)
    fd = se3.se3_log(se3.inverse(T) @ T2) / h
    # Forward difference: O(h * accel) = 1e-6 * 4 plus the log's round-off
    # (1e-16 / 1e-6 = 1e-10): 1e-5 absolute.
    np.testing.assert_allclose(fd, twist, atol=1e-5)


def test_cartesian_path_validates_input():
    with pytest.raises(InvalidInputError):
        CartesianPath(np.eye(4), np.eye(4), speed=0.0)
    path = CartesianPath(np.eye(4), np.eye(4))
    assert path.duration == 0.0
    np.testing.assert_array_equal(path.sample(1.0)[0], np.eye(4))
