"""Tests of urctl.planning.planner: exact endpoints, determinism, proven and sampled-clear
segments, pose goals, the PlanningError reasons, and a few solved problems."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import urctl
from urctl.collision import Box, CollisionChecker, Scene, Sphere
from urctl.errors import InvalidInputError, PlanningError
from urctl.kinematics.fk import fk
from urctl.planning import JointPath, PlanOptions, goal_candidates, plan
from urctl.tools import GRIPPER

UR5 = urctl.model("ur5")
Q_HOME = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
Q0 = np.array([-0.6, -1.57, 1.57, -1.57, -1.57, 0.0])
Q1 = np.array([0.6, -1.57, 1.57, -1.57, -1.57, 0.0])
WALL = Scene(obstacles=(Box(center=(-0.35, 0.0, 0.225), size=(0.3, 0.06, 0.45)),))
#: Clearance tolerated below the margins on sampled configurations of a proven segment:
#: rounding of the distance arithmetic (~1e-16 m), with room.
PROOF_TOL = 1e-9


def assert_path_ok(path: JointPath, chk: CollisionChecker, q_start, q_goal=None) -> None:  # type: ignore[no-untyped-def]
    q = path.q
    assert q.ndim == 2 and q.shape[1] == 6 and len(q) >= 2
    assert np.array_equal(q[0], q_start)  # exactly, not approximately
    if q_goal is not None:
        assert np.array_equal(q[-1], q_goal)
    assert np.all(q >= UR5.q_min) and np.all(q <= UR5.q_max)
    for a, b in itertools.pairwise(q):
        assert chk.edge_free(a, b), (a.tolist(), b.tolist())
        t = np.linspace(0.0, 1.0, 500)
        cl = chk.clearance(a + t[:, None] * (b - a))
        assert cl.min() >= -PROOF_TOL
    # the reported length and clearance describe this path
    L = float(np.sum(np.linalg.norm(np.diff(q, axis=0), axis=-1)))
    assert path.length_rad == pytest.approx(L, rel=1e-12)  # the same sum
    assert path.min_clearance_m >= 0.0  # distances (no margins) on a margin-keeping path


def test_direct_path() -> None:
    q_goal = np.array([1.2, -1.3, 1.4, -1.6, -1.57, 0.0])
    path = plan(UR5, Q_HOME, q_goal)
    assert path.direct and path.iterations == 0 and len(path.q) == 2
    assert_path_ok(path, CollisionChecker(UR5), Q_HOME, q_goal)
    d = path.to_dict()
    assert d["success"] is True and d["waypoints"] == path.q.tolist()


def test_wall_problem_is_not_direct_and_is_solved() -> None:
    chk = CollisionChecker(UR5, WALL)
    assert not chk.edge_free(Q0, Q1)
    path = plan(UR5, Q0, Q1, scene=WALL, options=PlanOptions(1))
    assert not path.direct and len(path.q) >= 3 and path.iterations > 0
    assert_path_ok(path, chk, Q0, Q1)


@pytest.mark.parametrize("seed", [0, 3])
def test_same_seed_same_path(seed: int) -> None:
    a = plan(UR5, Q0, Q1, scene=WALL, options=PlanOptions(seed))
    b = plan(UR5, Q0, Q1, scene=WALL, options=PlanOptions(seed))
    assert np.array_equal(a.q, b.q)
    assert a.iterations == b.iterations and a.goal_index == b.goal_index


def test_seeds_do_not_leak_between_calls() -> None:
    """A call with another seed in between does not change the path for this seed."""
    a = plan(UR5, Q0, Q1, scene=WALL, options=PlanOptions(2))
    plan(UR5, Q0, Q1, scene=WALL, options=PlanOptions(5))
    np.random.seed(123)  # noqa: NPY002 - the global generator must not matter
    b = plan(UR5, Q0, Q1, scene=WALL, options=PlanOptions(2))
    assert np.array_equal(a.q, b.q)


def test_pose_goal_reaches_the_pose() -> None:
    q_goal = np.array([0.5, -1.2, 1.7, -2.0, -1.57, 0.3])
    T_tcp = fk(UR5, q_goal) @ GRIPPER.T_tool0_tcp
    chk = CollisionChecker(UR5, WALL, GRIPPER)
    path = plan(UR5, Q0, T_tcp, scene=WALL, tool=GRIPPER, options=PlanOptions(0))
    assert_path_ok(path, chk, Q0)
    T_end = fk(UR5, path.q[-1]) @ GRIPPER.T_tool0_tcp
    # 1e-9 m (and rad): analytic IK followed by FK, exact up to rounding
    np.testing.assert_allclose(T_end, T_tcp, atol=1e-9)
    cands = goal_candidates(UR5, T_tcp, Q0, GRIPPER.T_tool0_tcp)
    assert any(np.array_equal(path.q[-1], c) for c in cands)  # one of the candidates, exactly


def test_goal_index_refers_to_goal_candidates() -> None:
    q_goal = np.array([0.5, -1.2, 1.7, -2.0, -1.57, 0.3])
    T_tcp = fk(UR5, q_goal) @ GRIPPER.T_tool0_tcp
    # a wall thick enough to block the preferred solution on the meshes' own shape (the
    # thinner WALL blocks it only on the fatter capsules)
    wall = Scene(obstacles=(Box(center=(-0.35, 0.0, 0.225), size=(0.3, 0.16, 0.45)),))
    chk = CollisionChecker(UR5, wall, GRIPPER)
    plain = goal_candidates(UR5, T_tcp, Q0, GRIPPER.T_tool0_tcp)
    assert chk.clearance(plain)[0] < 0  # the policy without the body prefers a blocked one
    cands = goal_candidates(UR5, T_tcp, Q0, GRIPPER.T_tool0_tcp, collision=chk)
    free = chk.clearance(cands) >= 0
    assert free.any() <= free[0]  # with it (what plan does), a free one comes first if any is
    path = plan(UR5, Q0, T_tcp, scene=wall, tool=GRIPPER, options=PlanOptions(0))
    assert np.array_equal(path.q[-1], cands[path.goal_index])


def test_goal_candidates_all_reach_the_pose() -> None:
    q_goal = np.array([0.5, -1.2, 1.7, -2.0, -1.57, 0.3])
    T = fk(UR5, q_goal)
    cands = goal_candidates(UR5, T, Q_HOME)
    assert 1 <= len(cands) <= 8
    for q in cands:
        np.testing.assert_allclose(fk(UR5, q), T, atol=1e-9)  # same: IK then FK
        assert np.all(q >= UR5.q_min) and np.all(q <= UR5.q_max)
    # distinct solutions
    for i in range(len(cands)):
        for j in range(i):
            assert not np.allclose(cands[i], cands[j], atol=1e-9)


def _tool_sphere(q: np.ndarray, r: float = 0.05) -> Scene:
    W, _ = CollisionChecker(UR5).world_capsules(q)
    return Scene(obstacles=(Sphere(W[-1, 1], r),), names=("ball",))


def test_start_in_collision() -> None:
    scene = _tool_sphere(Q0)
    with pytest.raises(PlanningError) as exc:
        plan(UR5, Q0, Q1, scene=scene)
    assert exc.value.reason == "start"
    msg = str(exc.value)
    assert "wrist_3_link" in msg and "ball" in msg and "mm" in msg


def test_goal_in_collision() -> None:
    scene = _tool_sphere(Q1)
    with pytest.raises(PlanningError) as exc:
        plan(UR5, Q0, Q1, scene=scene)
    assert exc.value.reason == "goal"
    msg = str(exc.value)
    assert "wrist_3_link" in msg and "ball" in msg
    # a pose goal inside the obstacle: every IK solution is in collision
    with pytest.raises(PlanningError) as exc:
        plan(UR5, Q0, fk(UR5, Q1), scene=scene)
    assert exc.value.reason == "goal" and "every IK solution" in str(exc.value)


def test_goal_in_self_collision_names_the_links() -> None:
    q_bad = np.array([0.0, -1.57, 2.9, 0.0, 0.0, 0.0])  # forearm folded onto the upper arm
    chk = CollisionChecker(UR5)
    assert chk.clearance1(q_bad) < 0
    a, b, _ = chk.closest(q_bad, with_margins=True)
    with pytest.raises(PlanningError) as exc:
        plan(UR5, Q_HOME, q_bad)
    assert exc.value.reason == "goal" and a in str(exc.value) and b in str(exc.value)


def test_unreachable_pose_goal() -> None:
    T = np.eye(4)
    T[:3, 3] = (3.0, 0.0, 0.5)  # 3 m away: out of reach
    with pytest.raises(PlanningError) as exc:
        plan(UR5, Q_HOME, T)
    assert exc.value.reason == "goal"


def test_impossible_problem_times_out() -> None:
    """The shoulder-lift joint's other band (q2 + 2 pi): every path from the start's band
    sweeps the upper arm through the table (PLANNING.md), so no path exists."""
    q_goal = Q0.copy()
    q_goal[1] += 2 * math.pi
    assert CollisionChecker(UR5).clearance1(q_goal) >= 0  # the goal itself is free
    with pytest.raises(PlanningError) as exc:
        plan(UR5, Q0, q_goal, options=PlanOptions(timeout_s=0.25))
    assert exc.value.reason == "timeout" and "RRT-Connect" in str(exc.value)


def _tabletop(rng: np.random.Generator) -> tuple[Scene, np.ndarray, np.ndarray]:
    """Start and goal on either side of a post standing in the arm's sweep, plus two boxes."""
    qa = Q_HOME + rng.normal(0.0, 0.3, 6)
    qb = Q_HOME + rng.normal(0.0, 0.3, 6)
    qa[0], qb[0] = rng.uniform(-1.6, -0.9), rng.uniform(0.9, 1.6)
    boxes = []
    mid = 0.5 * (qa[0] + qb[0]) + math.pi  # the shoulder pan's zero points along -x
    r = rng.uniform(0.4, 0.55)
    boxes.append(Box((r * math.cos(mid), r * math.sin(mid), 0.3), (0.1, 0.1, 0.6), (0, 0, mid)))
    for _ in range(2):
        a, rr, h = rng.uniform(-math.pi, math.pi), rng.uniform(0.4, 0.7), rng.uniform(0.05, 0.2)
        boxes.append(Box((rr * math.cos(a), rr * math.sin(a), 0.5 * h), (0.08, 0.08, h), (0, 0, a)))
    scene = Scene(obstacles=tuple(boxes))
    chk = CollisionChecker(UR5, scene)
    if chk.clearance1(qa) <= 0 or chk.clearance1(qb) <= 0:
        return _tabletop(rng)
    return scene, qa, qb


@pytest.mark.parametrize("seed", range(6))
def test_random_tabletop_problems_are_solved(seed: int) -> None:
    scene, qa, qb = _tabletop(np.random.default_rng(100 + seed))
    path = plan(UR5, qa, qb, scene=scene, options=PlanOptions(seed, 3.0))
    assert_path_ok(path, CollisionChecker(UR5, scene), qa, qb)


def test_some_tabletop_problems_needed_a_search() -> None:
    """The random problems above are not all trivially direct: their straight joint lines
    are blocked for some (checked here directly, independent of test order)."""
    blocked = 0
    for seed in range(6):
        scene, qa, qb = _tabletop(np.random.default_rng(100 + seed))
        blocked += not CollisionChecker(UR5, scene).edge_free(qa, qb)
    assert blocked >= 1


def test_path_has_no_zero_length_segments() -> None:
    for seed in range(4):
        path = plan(UR5, Q0, Q1, scene=WALL, options=PlanOptions(seed))
        seg = np.linalg.norm(np.diff(path.q, axis=0), axis=-1)
        assert np.all(seg > 1e-9), (seed, seg.tolist())


def test_bad_inputs() -> None:
    with pytest.raises(InvalidInputError, match="timeout"):
        plan(UR5, Q0, Q1, options=PlanOptions(timeout_s=0.0))
    with pytest.raises(InvalidInputError, match="q_start"):
        plan(UR5, np.zeros(5), Q1)
    with pytest.raises(InvalidInputError, match="limits"):
        plan(UR5, Q0, Q1 + np.array([7.0, 0, 0, 0, 0, 0]))
    with pytest.raises(InvalidInputError, match="goal"):
        plan(UR5, Q0, np.zeros(5))


def test_trajectory_of_a_path_visits_the_waypoints() -> None:
    path = plan(UR5, Q0, Q1, scene=WALL, options=PlanOptions(1))
    traj = path.trajectory(UR5, speed=0.5, accel=0.5)
    for k, t in enumerate(traj.starts):
        q, _ = traj.sample(float(t))
        # 1e-12 rad: a segment's start is sampled at its own time 0 (exact) ...
        np.testing.assert_allclose(q, path.q[k], atol=1e-12)
    assert np.array_equal(traj.sample(traj.duration)[0], path.q[-1])  # ... and the end exactly


def test_bisection_edge_proof_holds_on_dense_samples() -> None:
    """The edge check the search and the checker share (conservative advancement in bisection
    order, ``collision._advance``): on 300 random
    edges among a shelf's boards, an edge called free keeps the margins at 2000 samples, and
    the prefix reported proven from the first end keeps them too; an edge called blocked has
    a sample (or an evaluated configuration) below the margins within it. The trees' variant
    that does not creep toward a blocked far end (``creep`` 0) gives the same verdict and a
    prefix no longer than the creeping one's, and that prefix keeps the margins too."""
    from urctl.collision import _kernels, checker
    from urctl.collision.checker import MAX_EVALS, MIN_STEP

    boards = Scene(
        obstacles=(
            Box(center=(0.55, 0.0, 0.4), size=(0.3, 0.02, 0.8)),
            Box(center=(0.55, 0.0, 0.4), size=(0.3, 0.6, 0.02)),
            Box(center=(0.55, 0.3, 0.4), size=(0.3, 0.02, 0.8)),
        )
    )
    chk = checker(UR5, boards)
    rng = np.random.default_rng(21)
    t = np.linspace(0.0, 1.0, 2000)[:, None]
    seen = {0: 0, 1: 0, -1: 0}
    crept = 0
    for _ in range(300):
        a = rng.uniform(-np.pi, np.pi, 6)
        a[1] = rng.uniform(-np.pi + 0.3, -0.3)
        if chk.clearance1(a) < 0:
            continue
        b = a + rng.uniform(-1.5, 1.5, 6)
        st, c_seen, proven, n_evals = chk.edge(a, b)
        res = (c_seen, proven)
        seen[st] += 1
        cl = chk.clearance(a + t * (b - a))
        if st == 1:
            assert res[1] == 1.0 and cl.min() >= -PROOF_TOL
        else:
            f = float(res[1])
            assert 0.0 <= f < 1.0
            assert chk.clearance(a + t * f * (b - a)).min() >= -PROOF_TOL  # the prefix
        if st == 0:
            assert res[0] < 0.0  # it saw a configuration below the margins
        r0 = np.zeros(3)
        st0 = _kernels.edge_p(a, b, *chk._pk, MIN_STEP, MAX_EVALS, 0, r0)
        assert st0 == st and r0[1] <= res[1] and r0[2] <= n_evals
        assert chk.clearance(a + t * r0[1] * (b - a)).min() >= -PROOF_TOL
        crept += r0[1] < res[1]
    assert seen[1] >= 30 and seen[0] >= 30  # both kinds were exercised
    assert crept >= 10  # creeping made a difference on some blocked edges


def test_a_read_only_start_loads_no_kernel_inside_the_timed_work() -> None:
    """plan() loads its kernels before its clock starts (``load_time_s``); a start that is
    read-only (a model's ``home``, what ``urctl plan`` passes by default) must not make it
    load them for read-only arrays, or the writable goals load them again inside the timed
    work (~70 ms of a 0.3 ms direct plan). A fresh process, so no other test loaded them."""
    import subprocess
    import sys

    code = (
        "import numpy as np, urctl\n"
        "from urctl.collision import _kernels as K\n"
        "m = urctl.model('ur5')\n"
        "assert not m.home.flags.writeable\n"
        "urctl.plan(m, m.home, np.array([1.2, -1.3, 1.4, -1.6, -1.57, 0.0]))\n"
        "for f in (K.edge_p, K.query_batch_p):\n"
        "    assert len(f.signatures) == 1, [str(s) for s in f.signatures]\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
