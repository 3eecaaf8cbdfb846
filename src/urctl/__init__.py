"""urctl: plan and run motions for Universal Robots arms.

``import urctl`` needs numpy only. Heavy parts (MuJoCo, OpenCV, viser, ur_rtde) are
optional extras imported by the modules that use them.
"""

from urctl import se3
from urctl.errors import (
    ControlError,
    InvalidInputError,
    InvalidPoseError,
    SafetyError,
    UnknownModelError,
    UnreachablePoseError,
    UrctlError,
)
from urctl.kinematics import (
    fk,
    fk_all,
    ik,
    jacobian_body,
    jacobian_space,
    manipulability,
    select_ik,
    select_solution,
    singularity_factors,
    singularity_measure,
)
from urctl.models import MODEL_NAMES, URModel, from_dh, model

__version__ = "0.1.0"

__all__ = [
    "MODEL_NAMES",
    "ControlError",
    "InvalidInputError",
    "InvalidPoseError",
    "SafetyError",
    "URModel",
    "UnknownModelError",
    "UnreachablePoseError",
    "UrctlError",
    "fk",
    "fk_all",
    "from_dh",
    "ik",
    "jacobian_body",
    "jacobian_space",
    "manipulability",
    "model",
    "se3",
    "select_ik",
    "select_solution",
    "singularity_factors",
    "singularity_measure",
]
