"""Space and body Jacobians of UR arms, manipulability and singularity measures (batched).

Twists are ordered ``[v; w]`` (MLS). The space Jacobian ``J_s`` maps joint rates to the
spatial twist of ``tool0`` expressed in ``base``; the body Jacobian ``J_b = Ad(T_base_tool0^-1) J_s``
maps them to the body twist in ``tool0`` (or in ``tcp`` when ``T_tool0_tcp`` is given).
"""

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl import se3
from urctl.kinematics.fk import as_joints, fk_all
from urctl.models import URModel

__all__ = [
    "SingularityFactors",
    "jacobian_body",
    "jacobian_space",
    "manipulability",
    "singularity_factors",
    "singularity_measure",
]

Array = NDArray[np.float64]


def jacobian_space(model: URModel, q: ArrayLike) -> Array:
    """Space Jacobian ``(..., 6, 6)`` in ``base`` at joint angles ``q`` (rad); rows ``[v; w]``.

    Column i is the unit twist of joint i expressed in ``base``: ``[-w_i x p_i; w_i]`` with
    ``w_i`` the joint axis (z of DH frame i-1) and ``p_i`` a point on it.
    """
    frames = fk_all(model, as_joints(q))
    z = frames[..., :6, :3, 2]  # axes of joints 1..6: z of DH frames 0..5
    p = frames[..., :6, :3, 3]
    v = -np.cross(z, p)
    J = np.concatenate([v, z], axis=-1)  # (..., 6 joints, 6)
    return np.swapaxes(J, -1, -2)


def jacobian_body(model: URModel, q: ArrayLike, T_tool0_tcp: ArrayLike | None = None) -> Array:
    """Body Jacobian ``(..., 6, 6)`` in ``tool0`` (or ``tcp`` if ``T_tool0_tcp`` is given); rows ``[v; w]``."""
    qa = as_joints(q)
    frames = fk_all(model, qa)
    T_base_tool0 = frames[..., 6, :, :]
    Js = jacobian_space(model, qa)
    T = T_base_tool0 if T_tool0_tcp is None else T_base_tool0 @ np.asarray(T_tool0_tcp, float)
    return se3.adjoint(se3.inverse(T)) @ Js


def manipulability(model: URModel, q: ArrayLike) -> Array:
    """Yoshikawa manipulability ``sqrt(det(J J^T)) = |det J|`` (m^3 for UR's 6x6 Jacobian)."""
    return np.abs(np.linalg.det(jacobian_space(model, q)))


class SingularityFactors(NamedTuple):
    """The three factors of ``det J = a2 a3 sin(q3) sin(q5) * shoulder`` for UR's structure.

    ``shoulder_m``: distance (m) of the wrist from joint 1's axis in the arm plane
    (``a2 cos q2 + a3 cos(q2+q3) + d5 sin(q2+q3+q4)``), zero at the shoulder singularity;
    ``elbow_sin``: ``|sin q3|``, zero with the arm stretched or folded;
    ``wrist_sin``: ``|sin q5|``, zero when joints 4 and 6 line up.
    """

    shoulder_m: Array
    elbow_sin: Array
    wrist_sin: Array


def singularity_factors(model: URModel, q: ArrayLike) -> SingularityFactors:
    """Per-type distances to the shoulder, elbow and wrist singularities (see :class:`SingularityFactors`)."""
    qa = as_joints(q) + model.q_offset
    q2, q3, q4, q5 = qa[..., 1], qa[..., 2], qa[..., 3], qa[..., 4]
    a2, a3, d5 = model.a[1], model.a[2], model.d[4]
    shoulder = np.abs(a2 * np.cos(q2) + a3 * np.cos(q2 + q3) + d5 * np.sin(q2 + q3 + q4))
    return SingularityFactors(shoulder, np.abs(np.sin(q3)), np.abs(np.sin(q5)))


def singularity_measure(model: URModel, q: ArrayLike) -> Array:
    """A unitless distance to the nearest singularity in ``[0, 1]``: 0 at a singularity.

    ``min(shoulder_m / (|a2| + |a3|), |sin q3|, |sin q5|)``; about 0.05 means ~3 degrees
    (or ~4 cm at the shoulder of a UR5) from singular.
    """
    f = singularity_factors(model, q)
    scale = abs(model.a[1]) + abs(model.a[2])
    return np.minimum(np.minimum(f.shoulder_m / scale, f.elbow_sin), f.wrist_sin)
