"""Collision-free joint paths for the arm (direct, then RRT-Connect, shortcut, timed).

>>> import numpy as np, urctl
>>> from urctl.collision import Box, Scene
>>> q0 = np.array([-0.6, -1.57, 1.57, -1.57, -1.57, 0.0])
>>> q1 = np.array([0.6, -1.57, 1.57, -1.57, -1.57, 0.0])
>>> wall = Scene(obstacles=(Box(center=(-0.35, 0.0, 0.225), size=(0.3, 0.06, 0.45)),))
>>> from urctl.planning import PlanOptions
>>> path = urctl.plan(urctl.model("ur5"), q0, q1, scene=wall, options=PlanOptions(seed=1))
>>> path.direct, len(path.q) >= 3, bool(path.min_clearance_m > 0)
(False, True, True)
"""

from __future__ import annotations

from urctl.planning.planner import JointPath, PlanOptions, goal_candidates, plan, shortcut

__all__ = ["JointPath", "PlanOptions", "goal_candidates", "plan", "shortcut"]
