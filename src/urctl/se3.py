"""Lie-group math on SO(3) and SE(3), batched over leading axes, numpy only.

Conventions (see docs/design.md):

* A pose ``T_a_b`` is a ``(..., 4, 4)`` float64 homogeneous matrix: frame b in frame a.
* A twist is ordered ``[v; w]`` as in Murray-Li-Sastry (MLS): linear part first.
* A rotation vector ``r`` (axis times angle, radians) is UR's ``[rx, ry, rz]``;
  a pose vector is UR's ``[x, y, z, rx, ry, rz]`` (metres, radians).

Every function accepts arrays with any number of leading batch axes.
The exp/log maps are numerically stable near the identity and near an angle of pi.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl.errors import InvalidInputError, InvalidPoseError

__all__ = [
    "ORTHONORMAL_TOL",
    "adjoint",
    "as_pose",
    "inverse",
    "matrix_from_quat",
    "pose_from_vector",
    "pose_to_vector",
    "position_error",
    "quat_from_matrix",
    "rotation_angle",
    "rotation_error",
    "se3_exp",
    "se3_log",
    "skew",
    "so3_exp",
    "so3_log",
    "unskew",
    "validate_pose",
]

Array = NDArray[np.float64]

#: Largest ``|R^T R - I|`` entry (and ``|det R - 1|``) accepted as orthonormal.
#: 1e-6 admits poses printed with 6-7 significant digits and rejects real mistakes.
ORTHONORMAL_TOL = 1e-6

# Below this angle (rad) the series expansions are used; their truncation error
# is O(theta^4) ~ 1e-16 there, the same as the closed forms' rounding error.
_SMALL_ANGLE = 1e-4
# Above pi - this angle the rotation axis is read from the symmetric part of R,
# because sin(theta) in the skew part loses all precision near pi.
_NEAR_PI = 1e-3


def _as_float(x: ArrayLike, name: str, trailing: tuple[int, ...]) -> Array:
    arr = np.asarray(x, dtype=np.float64)
    if arr.shape[arr.ndim - len(trailing) :] != trailing or arr.ndim < len(trailing):
        raise InvalidInputError(
            f"{name} must have shape (..., {', '.join(map(str, trailing))}), got {arr.shape}"
        )
    return arr


def skew(w: ArrayLike) -> Array:
    """Skew-symmetric matrix ``[w]`` with ``[w] @ u == cross(w, u)``; ``(..., 3) -> (..., 3, 3)``."""
    w = _as_float(w, "w", (3,))
    out = np.zeros((*w.shape[:-1], 3, 3))
    out[..., 0, 1] = -w[..., 2]
    out[..., 0, 2] = w[..., 1]
    out[..., 1, 0] = w[..., 2]
    out[..., 1, 2] = -w[..., 0]
    out[..., 2, 0] = -w[..., 1]
    out[..., 2, 1] = w[..., 0]
    return out


def unskew(W: ArrayLike) -> Array:
    """Inverse of :func:`skew` (the "vee" map), using the antisymmetric part; ``(..., 3, 3) -> (..., 3)``."""
    W = _as_float(W, "W", (3, 3))
    return 0.5 * np.stack(
        [W[..., 2, 1] - W[..., 1, 2], W[..., 0, 2] - W[..., 2, 0], W[..., 1, 0] - W[..., 0, 1]],
        axis=-1,
    )


def so3_exp(r: ArrayLike) -> Array:
    """Rotation matrix of rotation vector ``r`` (radians), Rodrigues' formula; ``(..., 3) -> (..., 3, 3)``."""
    if type(r) is np.ndarray and r.shape == (3,) and r.dtype == np.float64:
        return _so3_exp_single(float(r[0]), float(r[1]), float(r[2]))
    r = _as_float(r, "r", (3,))
    theta2 = np.einsum("...i,...i->...", r, r)
    theta = np.sqrt(theta2)
    small = theta < _SMALL_ANGLE
    safe = np.where(small, 1.0, theta)
    # A = sin(t)/t, B = (1 - cos t)/t^2, with Taylor series near zero.
    A = np.where(small, 1.0 - theta2 / 6.0, np.sin(safe) / safe)
    B = np.where(small, 0.5 - theta2 / 24.0, (1.0 - np.cos(safe)) / (safe * safe))
    K = skew(r)
    KK = K @ K
    return np.eye(3) + A[..., None, None] * K + B[..., None, None] * KK


def _so3_exp_single(x: float, y: float, z: float) -> Array:
    """Rodrigues' formula for one rotation vector with the math module (no array overhead)."""
    t2 = x * x + y * y + z * z
    if t2 < _SMALL_ANGLE * _SMALL_ANGLE:
        A = 1.0 - t2 / 6.0
        B = 0.5 - t2 / 24.0
    else:
        t = math.sqrt(t2)
        A = math.sin(t) / t
        B = (1.0 - math.cos(t)) / t2
    return np.array(
        [
            [1.0 - B * (y * y + z * z), B * x * y - A * z, B * x * z + A * y],
            [B * x * y + A * z, 1.0 - B * (x * x + z * z), B * y * z - A * x],
            [B * x * z - A * y, B * y * z + A * x, 1.0 - B * (x * x + y * y)],
        ]
    )


def rotation_angle(R: ArrayLike) -> Array:
    """Angle in ``[0, pi]`` (radians) of rotation matrices ``(..., 3, 3)``, stable at 0 and pi."""
    R = _as_float(R, "R", (3, 3))
    s = np.linalg.norm(unskew(R), axis=-1)  # sin(theta)
    c = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)  # cos(theta)
    return np.arctan2(s, c)


def so3_log(R: ArrayLike) -> Array:
    """Rotation vector (radians) of rotation matrices; ``(..., 3, 3) -> (..., 3)``, angle in ``[0, pi]``.

    Near pi the axis comes from the symmetric part of ``R`` (column of ``R + R^T`` with
    the largest diagonal), its sign from the antisymmetric part.
    """
    R = _as_float(R, "R", (3, 3))
    theta = rotation_angle(R)
    vee = unskew(R)  # sin(theta) * axis
    small = theta < _SMALL_ANGLE
    near_pi = theta > np.pi - _NEAR_PI
    safe_sin = np.where(small | near_pi, 1.0, np.sin(theta))
    factor = np.where(small, 1.0 + theta * theta / 6.0, theta / safe_sin)
    r = factor[..., None] * vee
    if np.any(near_pi):
        # uu^T = (sym(R) - cos(t) I) / (1 - cos(t))
        c = np.cos(theta)
        S = 0.5 * (R + np.swapaxes(R, -1, -2)) - c[..., None, None] * np.eye(3)
        S = S / np.maximum(1.0 - c, 1e-300)[..., None, None]
        diag = np.diagonal(S, axis1=-2, axis2=-1)
        k = np.argmax(diag, axis=-1)
        col = np.take_along_axis(S, k[..., None, None], axis=-1)[..., 0]
        dk = np.take_along_axis(diag, k[..., None], axis=-1)
        axis = col / np.sqrt(np.maximum(dk, 1e-300))
        axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
        sign = np.where(np.einsum("...i,...i->...", axis, vee) < 0.0, -1.0, 1.0)
        r_pi = (sign * theta)[..., None] * axis
        r = np.where(near_pi[..., None], r_pi, r)
    return r


def _left_jacobian_inv_coeff(theta: Array) -> Array:
    """Coefficient ``(1/t^2)(1 - t sin t / (2 (1 - cos t)))`` of ``W^2`` in ``V^-1`` (series near 0)."""
    small = theta < _SMALL_ANGLE
    t = np.where(small, 1.0, theta)
    # t sin t / (2 (1 - cos t)) == (t/2) cot(t/2); the half-angle form avoids the
    # cancellation in 1 - cos t, which cost ~1e-8 relative accuracy for t in 1e-4..1e-2.
    half = 0.5 * t
    exact = (1.0 - half * np.cos(half) / np.sin(half)) / (t * t)
    return np.where(small, 1.0 / 12.0 + theta * theta / 720.0, exact)


def se3_exp(xi: ArrayLike) -> Array:
    """Pose reached by the unit-time motion along twist ``xi = [v; w]``; ``(..., 6) -> (..., 4, 4)``."""
    xi = _as_float(xi, "xi", (6,))
    v, w = xi[..., :3], xi[..., 3:]
    theta2 = np.einsum("...i,...i->...", w, w)
    theta = np.sqrt(theta2)
    small = theta < _SMALL_ANGLE
    t = np.where(small, 1.0, theta)
    # (1 - cos t) / t^2 written as 2 sin^2(t/2) / t^2: no cancellation for small t.
    sinc_half = np.sin(0.5 * t) / (0.5 * t)
    B = np.where(small, 0.5 - theta2 / 24.0, 0.5 * sinc_half * sinc_half)
    C = np.where(small, 1.0 / 6.0 - theta2 / 120.0, (t - np.sin(t)) / (t * t * t))
    W = skew(w)
    WW = W @ W
    V = np.eye(3) + B[..., None, None] * W + C[..., None, None] * WW
    T = np.zeros((*xi.shape[:-1], 4, 4))
    T[..., :3, :3] = so3_exp(w)
    T[..., :3, 3] = np.einsum("...ij,...j->...i", V, v)
    T[..., 3, 3] = 1.0
    return T


def se3_log(T: ArrayLike) -> Array:
    """Twist ``xi = [v; w]`` with ``se3_exp(xi) == T`` and ``|w| <= pi``; ``(..., 4, 4) -> (..., 6)``.

    The closed form of Murray, Li and Sastry (MLS): ``w = so3_log(R)``, ``v = A(w)^-1 p``
    with ``A`` the left Jacobian of SO(3), written so it stays stable at zero rotation and
    at a rotation of pi.
    """
    T = _as_float(T, "T", (4, 4))
    w = so3_log(T[..., :3, :3])
    theta = np.linalg.norm(w, axis=-1)
    W = skew(w)
    V_inv = np.eye(3) - 0.5 * W + _left_jacobian_inv_coeff(theta)[..., None, None] * (W @ W)
    v = np.einsum("...ij,...j->...i", V_inv, T[..., :3, 3])
    return np.concatenate([v, w], axis=-1)


def inverse(T: ArrayLike) -> Array:
    """Inverse of rigid transforms, ``T_b_a`` from ``T_a_b``; ``(..., 4, 4)``."""
    T = _as_float(T, "T", (4, 4))
    R = T[..., :3, :3]
    Rt = np.swapaxes(R, -1, -2)
    out = np.zeros_like(T)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def adjoint(T: ArrayLike) -> Array:
    """Adjoint ``Ad_T`` mapping twists ``[v; w]`` in frame b to frame a for ``T = T_a_b``; ``(..., 6, 6)``."""
    T = _as_float(T, "T", (4, 4))
    R = T[..., :3, :3]
    P = skew(T[..., :3, 3])
    out = np.zeros((*T.shape[:-2], 6, 6))
    out[..., :3, :3] = R
    out[..., :3, 3:] = P @ R
    out[..., 3:, 3:] = R
    return out


def pose_from_vector(x: ArrayLike) -> Array:
    """Pose ``(..., 4, 4)`` from UR pose vectors ``[x, y, z, rx, ry, rz]`` (metres, rotation vector in radians)."""
    x = _as_float(x, "pose vector", (6,))
    if not np.all(np.isfinite(x)):
        raise InvalidPoseError("pose vector contains NaN or infinity; give six finite numbers")
    T = np.zeros((*x.shape[:-1], 4, 4))
    T[..., :3, :3] = so3_exp(x[..., 3:])
    T[..., :3, 3] = x[..., :3]
    T[..., 3, 3] = 1.0
    return T


def pose_to_vector(T: ArrayLike) -> Array:
    """UR pose vectors ``[x, y, z, rx, ry, rz]`` from poses ``(..., 4, 4)``; rotation angle in ``[0, pi]``."""
    T = _as_float(T, "T", (4, 4))
    return np.concatenate([T[..., :3, 3], so3_log(T[..., :3, :3])], axis=-1)


def validate_pose(T: ArrayLike, name: str = "pose", tol: float = ORTHONORMAL_TOL) -> Array:
    """Return ``T`` as a float64 array after checking it is a valid rigid transform.

    Raises :class:`~urctl.errors.InvalidPoseError` naming ``name`` and what is wrong when the
    shape is not ``(..., 4, 4)``, an entry is not finite, the rotation is not orthonormal with
    determinant +1 (to ``tol``), or the last row is not ``0 0 0 1``.
    """
    try:
        arr = np.asarray(T, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidPoseError(f"{name} must be a 4x4 numeric matrix ({exc})") from None
    if arr.ndim < 2 or arr.shape[-2:] != (4, 4):
        raise InvalidPoseError(f"{name} must have shape (..., 4, 4), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidPoseError(f"{name} contains NaN or infinity; every entry must be finite")
    last = arr[..., 3, :]
    if np.max(np.abs(last - np.array([0.0, 0.0, 0.0, 1.0])), initial=0.0) > tol:
        raise InvalidPoseError(
            f"{name} last row must be [0, 0, 0, 1], got {last.reshape(-1, 4)[0]}"
        )
    R = arr[..., :3, :3]
    gram_err = np.max(np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)), initial=0.0)
    if gram_err > tol:
        raise InvalidPoseError(
            f"{name} rotation is not orthonormal (|R^T R - I| = {gram_err:.2e} > {tol:.0e}); "
            "re-orthonormalise it or give a rotation vector"
        )
    det = np.linalg.det(R)
    if np.any(det < 0):
        raise InvalidPoseError(f"{name} rotation has determinant -1 (a reflection); flip one axis")
    return arr


def as_pose(x: ArrayLike, name: str = "pose") -> Array:
    """Accept a pose as a ``(..., 4, 4)`` matrix or a UR pose vector ``(..., 6)``; return validated matrix."""
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim >= 1 and arr.shape[-1] == 6 and (arr.ndim < 2 or arr.shape[-2:] != (4, 4)):
        if not np.all(np.isfinite(arr)):
            raise InvalidPoseError(f"{name} contains NaN or infinity; give six finite numbers")
        return pose_from_vector(arr)
    return validate_pose(arr, name)


def rotation_error(R: ArrayLike, R_goal: ArrayLike) -> Array:
    """docs/design.md rotation error ``sqrt(trace((R - R_goal)(R - R_goal)^T))`` (Frobenius norm, unitless).

    Accepts rotation matrices ``(..., 3, 3)`` or poses ``(..., 4, 4)``. It equals
    ``2 sqrt(2) sin(theta / 2)`` for a relative rotation angle ``theta``.
    """
    R = np.asarray(R, dtype=np.float64)
    G = np.asarray(R_goal, dtype=np.float64)
    R = R[..., :3, :3]
    G = G[..., :3, :3]
    D = R - G
    return np.sqrt(np.einsum("...ij,...ij->...", D, D))


def position_error(T: ArrayLike, T_goal: ArrayLike) -> Array:
    """docs/design.md position error ``||p - p_goal||`` in metres, for poses ``(..., 4, 4)`` or points ``(..., 3)``."""
    a = np.asarray(T, dtype=np.float64)
    b = np.asarray(T_goal, dtype=np.float64)
    pa = a[..., :3, 3] if a.shape[-2:] == (4, 4) else a
    pb = b[..., :3, 3] if b.shape[-2:] == (4, 4) else b
    return np.linalg.norm(pa - pb, axis=-1)


def quat_from_matrix(R: ArrayLike) -> Array:
    """Unit quaternions ``(w, x, y, z)`` of rotation matrices ``(..., 3, 3) -> (..., 4)``, w >= 0.

    Accepts poses ``(..., 4, 4)`` too (their rotation part). Shepperd's method: each matrix
    uses the largest of ``w, x, y, z`` as the pivot, so rotations near pi are as accurate as
    small ones. The order ``(w, x, y, z)`` is MuJoCo's and viser's.

    >>> quat_from_matrix(so3_exp([0.0, 0.0, math.pi / 2])).round(6).tolist()
    [0.707107, 0.0, 0.0, 0.707107]
    """
    R = np.asarray(R, dtype=np.float64)[..., :3, :3]
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    tr = m00 + m11 + m22
    pivot = np.argmax(np.stack([tr, m00, m11, m22], axis=-1), axis=-1)
    r21, r12 = R[..., 2, 1], R[..., 1, 2]
    r02, r20 = R[..., 0, 2], R[..., 2, 0]
    r10, r01 = R[..., 1, 0], R[..., 0, 1]
    tiny = 1e-300  # keeps sqrt's argument positive for the pivots that are not chosen
    with np.errstate(invalid="ignore", divide="ignore"):
        s0 = 2 * np.sqrt(np.maximum(1 + tr, tiny))
        s1 = 2 * np.sqrt(np.maximum(1 + m00 - m11 - m22, tiny))
        s2 = 2 * np.sqrt(np.maximum(1 - m00 + m11 - m22, tiny))
        s3 = 2 * np.sqrt(np.maximum(1 - m00 - m11 + m22, tiny))
        options = [
            np.stack([s0 / 4, (r21 - r12) / s0, (r02 - r20) / s0, (r10 - r01) / s0], axis=-1),
            np.stack([(r21 - r12) / s1, s1 / 4, (r01 + r10) / s1, (r02 + r20) / s1], axis=-1),
            np.stack([(r02 - r20) / s2, (r01 + r10) / s2, s2 / 4, (r12 + r21) / s2], axis=-1),
            np.stack([(r10 - r01) / s3, (r02 + r20) / s3, (r12 + r21) / s3, s3 / 4], axis=-1),
        ]
    q = np.empty((*R.shape[:-2], 4))
    for k in range(4):
        sel = pivot == k
        q[sel] = options[k][sel]
    q = q * np.where(q[..., :1] < 0, -1.0, 1.0)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def matrix_from_quat(wxyz: ArrayLike) -> Array:
    """Rotation matrices of quaternions ``(w, x, y, z)`` (normalised first), ``(..., 4) -> (..., 3, 3)``."""
    q = np.asarray(wxyz, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)
