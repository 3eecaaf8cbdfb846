"""Kinematics: pure, batched functions of a model and joint angles (numpy only)."""

from urctl.kinematics.fk import T_BASE_LINK_BASE, T_TOOL0_EE_LINK, fk, fk_all
from urctl.kinematics.ik import ik
from urctl.kinematics.jacobian import (
    jacobian_body,
    jacobian_space,
    manipulability,
    singularity_factors,
    singularity_measure,
)
from urctl.kinematics.select import select_ik, select_solution

__all__ = [
    "T_BASE_LINK_BASE",
    "T_TOOL0_EE_LINK",
    "fk",
    "fk_all",
    "ik",
    "jacobian_body",
    "jacobian_space",
    "manipulability",
    "select_ik",
    "select_solution",
    "singularity_factors",
    "singularity_measure",
]
