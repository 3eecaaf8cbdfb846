"""Per-step kinematics of the control loop for one configuration: TCP pose, body Jacobian at
the TCP, manipulability, singularity measure and table height, from one FK pass.

Uses the compiled kernels of :mod:`urctl.control._kernels` when numba is installed (about
10x faster per step), else the same computation with numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from urctl import se3
from urctl.control import _kernels
from urctl.control.safety import SafetyConfig
from urctl.kinematics.fk import fk_all
from urctl.kinematics.jacobian import singularity_measure
from urctl.models import URModel

Array = NDArray[np.float64]

_POINTS = [2, 3, 4, 5, 6]


@dataclass
class StepState:
    q: Array
    T_tcp: Array  # T_base_tcp
    J_body: Array  # 6x6 body Jacobian in the TCP frame, rows [v; w]
    manipulability: float
    singularity: float
    height: float  # lowest checked point above the table (m), world z


class StepKinematics:
    def __init__(self, model: URModel, T_tool0_tcp: Array, safety: SafetyConfig) -> None:
        self.model = model
        self.T_tool0_tcp = np.ascontiguousarray(T_tool0_tcp, dtype=float)
        self.T_tcp_tool0 = se3.inverse(self.T_tool0_tcp)
        self.Tw = np.asarray(safety.T_world_base, float)
        self.wz = np.ascontiguousarray(self.Tw[2, :4])
        self.scale = float(abs(model.a[1]) + abs(model.a[2]))
        self.dh = np.ascontiguousarray(
            np.stack([model.d, model.a, np.cos(model.alpha), np.sin(model.alpha), model.q_offset])
        )
        self.compiled = _kernels.HAVE_NUMBA and model.is_nominal_ur_geometry
        self.safety = safety
        # with a collision model the capsules contain the robot points: only the TCP is
        # checked here (an infinitely low margin disables the points)
        self.margin = safety.table_margin_m if safety.collision is None else -math.inf
        self.tcp_margin = safety.tcp_margin_m

    def tcp(self, q: Array) -> Array:
        return fk_all(self.model, q)[6] @ self.T_tool0_tcp

    def state(self, q: Array) -> StepState:
        q = np.ascontiguousarray(q, dtype=float)
        if self.compiled:
            T = np.empty((4, 4))
            J = np.empty((6, 6))
            manip, sing, h = _kernels.state(q, self.dh, self.T_tool0_tcp, self.wz, self.scale, T, J)
            return StepState(q, T, J, manip, sing, h)
        F = fk_all(self.model, q)
        T_tcp = F[6] @ self.T_tool0_tcp
        z = F[:6, :3, 2]
        p = F[:6, :3, 3]
        Js = np.empty((6, 6))
        Js[:3] = np.cross(p, z).T  # -z x p = p x z
        Js[3:] = z.T
        J_body = se3.adjoint(se3.inverse(T_tcp)) @ Js
        manip = abs(float(np.linalg.det(Js)))
        sing = float(singularity_measure(self.model, q))
        pts = F[_POINTS, :3, 3]
        hz = np.concatenate([pts @ self.Tw[2, :3], [T_tcp[:3, 3] @ self.Tw[2, :3]]]) + self.Tw[2, 3]
        return StepState(q, T_tcp, J_body, manip, sing, float(hz.min()))

    def clearance(self, q: Array) -> float:
        """Same as :func:`urctl.control.safety.table_clearance` for one configuration."""
        if self.compiled:
            return float(
                _kernels.clearance(
                    np.ascontiguousarray(q, dtype=float),
                    self.dh,
                    self.T_tool0_tcp,
                    self.wz,
                    self.margin,
                    self.tcp_margin,
                )
            )
        from urctl.control.safety import table_clearance

        return float(table_clearance(self.model, q, self.safety))

    @staticmethod
    def errors(st: StepState, T_goal: Array) -> tuple[float, float]:
        """docs/design.md position (m) and rotation errors of the TCP against ``T_goal``."""
        if _kernels.HAVE_NUMBA:
            pe, re = _kernels.pose_errors(st.T_tcp, T_goal)
            return float(pe), float(re)
        D = st.T_tcp[:3] - T_goal[:3]
        v = D.ravel()
        rot = float(v[[0, 1, 2, 4, 5, 6, 8, 9, 10]] @ v[[0, 1, 2, 4, 5, 6, 8, 9, 10]])
        pos = float(v[[3, 7, 11]] @ v[[3, 7, 11]])
        return math.sqrt(pos), math.sqrt(rot)

    def error_twist(self, st: StepState, T_goal: Array) -> Array:
        """Body error twist ``log(T_tcp^-1 T_goal)`` in the TCP frame, ``[v; w]``."""
        if _kernels.HAVE_NUMBA:
            out = np.empty(6)
            _kernels.log_error(st.T_tcp, np.ascontiguousarray(T_goal, dtype=float), out)
            return out
        return se3.se3_log(se3.inverse(st.T_tcp) @ T_goal)

    @staticmethod
    def adjoint_ff(st: StepState, T_goal: Array, ff_goal: Array) -> Array:
        """The goal's body twist expressed in the current TCP frame."""
        Tc = st.T_tcp
        R = Tc[:3, :3].T @ T_goal[:3, :3]
        p = Tc[:3, :3].T @ (T_goal[:3, 3] - Tc[:3, 3])
        w = R @ ff_goal[3:]
        out = np.empty(6)
        out[:3] = R @ ff_goal[:3]
        out[0] += p[1] * w[2] - p[2] * w[1]
        out[1] += p[2] * w[0] - p[0] * w[2]
        out[2] += p[0] * w[1] - p[1] * w[0]
        out[3:] = w
        return out
