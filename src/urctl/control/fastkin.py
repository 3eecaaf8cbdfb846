"""Per-step kinematics of the control loop for one configuration: TCP pose, body Jacobian at
the TCP, manipulability, singularity measure and table height, from one FK pass."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from urctl import se3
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
        self.T_tool0_tcp = np.asarray(T_tool0_tcp, float)
        self.T_tcp_tool0 = se3.inverse(self.T_tool0_tcp)
        self.Tw = np.asarray(safety.T_world_base, float)

    def tcp(self, q: Array) -> Array:
        return fk_all(self.model, q)[6] @ self.T_tool0_tcp

    def state(self, q: Array) -> StepState:
        q = np.asarray(q, float)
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

    @staticmethod
    def errors(st: StepState, T_goal: Array) -> tuple[float, float]:
        pe = float(np.linalg.norm(st.T_tcp[:3, 3] - T_goal[:3, 3]))
        D = st.T_tcp[:3, :3] - T_goal[:3, :3]
        return pe, float(np.sqrt(np.sum(D * D)))

    @staticmethod
    def error_twist(st: StepState, T_goal: Array) -> Array:
        """Body error twist ``log(T_tcp^-1 T_goal)`` in the TCP frame, ``[v; w]``."""
        return se3.se3_log(se3.inverse(st.T_tcp) @ T_goal)

    @staticmethod
    def adjoint_ff(st: StepState, T_goal: Array, ff_goal: Array) -> Array:
        """The goal's body twist expressed in the current TCP frame."""
        return se3.adjoint(se3.inverse(st.T_tcp) @ T_goal) @ ff_goal
