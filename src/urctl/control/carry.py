"""A held object's limits on a motion (:class:`CarryLimit`) and the creep model that predicts
how far it slips in the gripper's fingers over a timed motion (:func:`predicted_slip`), for
:meth:`urctl.control.timed.TimedPlanner.move_through`; the simulated grip's creep time
(:func:`sim_grip_creep_s`) from the simulation's contact parameters.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl.errors import InvalidInputError
from urctl.kinematics.fk import fk
from urctl.models import URModel

Array = NDArray[np.float64]

__all__ = [
    "GRAVITY",
    "VP_AXES",
    "CarryLimit",
    "max_tcp_accel",
    "predicted_slip",
    "search_level",
    "sim_grip_creep_s",
    "soft_contact_creep_s",
    "vp_across",
]

#: TCP axes across a parallel gripper's fingers (y, z: the pads' plane; they close along x).
VP_AXES = (1, 2)
#: Gravity (m/s^2), along world -z.
GRAVITY = 9.81
#: Halvings of the velocity-dependent acceleration bound tried for a held object's creep,
#: then bisections between the last too fast and the first slow enough.
CARRY_HALVINGS = 10
CARRY_BISECTIONS = 3


@dataclass(frozen=True)
class CarryLimit:
    """What a held object allows (:meth:`~urctl.control.timed.TimedPlanner.move_through`'s ``carry``).

    Attributes:
        accel_max: TCP linear acceleration limit (m/s^2), e.g. the grip's friction cone
            with a safety factor.
        creep_s: the grip's creep time in the fingers' plane (s): a held object slides
            across the pads at ``creep_s`` times the velocity-dependent (centripetal and
            Coriolis) part of the TCP's acceleration, ``Jdot qd``, along the TCP's y and z
            (0: it does not creep).
        axial_creep_s: along the fingers' closing axis (TCP x) the object moves at
            ``axial_creep_s`` times the specific force it needs there (``a - g``, m/s^2) ...
        finger_creep_s: ... plus ``finger_creep_s`` times the TCP's acceleration there (the
            fingers' own inertia): a gripper whose fingers press with a set force but are
            not held at a position along that axis.
        slip_budget_m: the slip (m) a motion may cause by these creeps (their time
            integrals, in the TCP frame); a motion predicted to slip more is timed with a
            bound on ``Jdot qd`` across the fingers, the highest found within the budget.
    """

    accel_max: float
    creep_s: float = 0.0
    axial_creep_s: float = 0.0
    finger_creep_s: float = 0.0
    slip_budget_m: float = 1e-3


def soft_contact_creep_s(
    solref_a: ArrayLike, solref_b: ArrayLike, solimp_a: ArrayLike, solimp_b: ArrayLike
) -> float:
    """Creep time (s) of a MuJoCo soft frictional contact between two geoms with these
    ``solref`` (time constant s, damping ratio) and ``solimp`` (``d0, d_max, width, ...``):
    the contact (equal ``solmix``) takes their means; its friction rows are a damper of
    rate ``2 / (d_max timeconst)`` on the sliding velocity, so an object held by it slides at
    ``d_max * timeconst / 2`` times an acceleration it must follow (the velocity-dependent
    TCP acceleration, which the held object is not driven along), far inside the friction
    cone. Measured on the 0.0115 s contact (0.0056 s): 25 mm/s at 4.5 m/s^2 (a pan turn),
    9.5 mm/s at 1.85 m/s^2, 70-80 mm/s at 13.7 m/s^2 (carries across the base); in a
    constant pan turn across the pads (0.5-4.5 m/s^2, linear in it) 5.3 ms on that contact
    and 0.96 ms on the 0.003 s one, where this predicts 1.46 ms: an upper bound, 1.5 times
    the creep there (the carry is slowed a little more than it must be)."""
    timeconst = 0.5 * (float(np.asarray(solref_a)[0]) + float(np.asarray(solref_b)[0]))
    d_max = 0.5 * (float(np.asarray(solimp_a)[1]) + float(np.asarray(solimp_b)[1]))
    if not (timeconst > 0 and 0 < d_max < 1):
        raise InvalidInputError(
            f"a soft contact needs timeconst > 0 s and 0 < d_max < 1, got {timeconst}, {d_max}"
        )
    return d_max * timeconst / 2.0


@functools.cache
def sim_grip_creep_s() -> float:
    """The simulated gripper's creep time (s, :attr:`CarryLimit.creep_s`): the pad-object
    contact the simulation gives the gripper (:data:`urctl.tools.PAD_SOLREF` /
    ``OBJECT_SOLREF`` 0.003 s, ``d_max`` 0.97: 1.46 ms) by :func:`soft_contact_creep_s`.
    Without MuJoCo (the ``sim`` extra) nothing simulated runs and no soft contact creeps: 0."""
    import importlib.util

    from urctl.tools import OBJECT_SOLIMP, OBJECT_SOLREF, PAD_SOLIMP, PAD_SOLREF

    if importlib.util.find_spec("mujoco") is None:
        return 0.0
    return soft_contact_creep_s(PAD_SOLREF, OBJECT_SOLREF, PAD_SOLIMP, OBJECT_SOLIMP)


def samples_of(traj: Any, dt: float = 0.002) -> tuple[Array, Array, Array]:
    """``traj`` sampled every ``dt`` (s) at most: positions, velocities, accelerations."""
    n = max(2, int(np.ceil(traj.duration / dt)) + 1)
    ts = np.linspace(0.0, traj.duration, n)
    try:
        q, qd, qdd = traj.sample(ts)
    except TypeError:  # a concatenation samples one time at a time
        q, qd, qdd = (np.array(z) for z in zip(*(traj.sample(float(t)) for t in ts), strict=True))
    return q, qd, qdd


def max_tcp_accel(model: URModel, T_tool0_tcp: Array, traj: Any) -> float:
    from urctl.trajectory.timing import tcp_acceleration

    q, qd, qdd = samples_of(traj)
    return float(np.max(np.linalg.norm(tcp_acceleration(model, q, qd, qdd, T_tool0_tcp), axis=1)))


def vp_across(model: URModel, T_tool0_tcp: Array, q: Array, qd: Array) -> Array:
    """Norm of the velocity-dependent TCP acceleration ``Jdot qd`` (m/s^2) along the TCP's
    ``VP_AXES``, per sample."""
    from urctl.trajectory.timing import tcp_acceleration

    a_vp = tcp_acceleration(model, q, qd, np.zeros_like(q), T_tool0_tcp)
    R = (fk(model, q) @ T_tool0_tcp)[:, :3, :3]
    a_tcp = np.einsum("nji,nj->ni", R, a_vp)
    return np.asarray(np.linalg.norm(a_tcp[:, list(VP_AXES)], axis=1))


def predicted_slip(
    model: URModel,
    T_tool0_tcp: Array,
    traj: Any,
    carry: CarryLimit,
    *,
    gravity_base: ArrayLike = (0.0, 0.0, -GRAVITY),
) -> float:
    """Slip (m) of an object held at the TCP over the timed motion ``traj`` by the creep
    model of :class:`CarryLimit`, in the TCP frame: across the pads ``creep_s`` times the
    time integral of ``Jdot qd`` (TCP y and z), along the closing axis (x) ``axial_creep_s``
    times that of the specific force ``a - g`` plus ``finger_creep_s`` times that of ``a``;
    sampled every 2 ms (trapezoid rule). ``gravity_base``: gravity in ``base`` (m/s^2)."""
    from urctl.trajectory.timing import tcp_acceleration

    q, qd, qdd = samples_of(traj)
    n = len(q)
    R = (fk(model, q) @ T_tool0_tcp)[:, :3, :3]
    a_vp = np.einsum("nji,nj->ni", R, tcp_acceleration(model, q, qd, np.zeros_like(q), T_tool0_tcp))
    a = np.einsum("nji,nj->ni", R, tcp_acceleration(model, q, qd, qdd, T_tool0_tcp))
    g = np.einsum("nji,j->ni", R, np.asarray(gravity_base, dtype=np.float64))
    ts = np.linspace(0.0, traj.duration, n)
    drift = np.zeros(3)
    drift[1:] = carry.creep_s * np.trapezoid(a_vp[:, 1:], ts, axis=0)
    drift[0] = carry.axial_creep_s * np.trapezoid(
        a[:, 0] - g[:, 0], ts
    ) + carry.finger_creep_s * np.trapezoid(a[:, 0], ts)
    return float(np.linalg.norm(drift))


def search_level(
    plan: Any,
    top: float,
    time_at: Callable[[float], Any],
    slip_of: Callable[[Any], float],
    budget_m: float,
) -> Any:
    """The motion timed at the highest bound ``level`` (m/s^2, from ``time_at(level)``)
    whose ``slip_of`` is within ``budget_m``: halving from ``top`` (at most
    ``CARRY_HALVINGS`` times) until one is, then ``CARRY_BISECTIONS`` geometric bisections
    between it and the last level that was not; the least slipping of ``plan`` and the
    tried motions when none is within the budget."""
    best, best_slip = plan, slip_of(plan)
    ok = None
    level = fail = top
    for _ in range(CARRY_HALVINGS):
        level *= 0.5
        cand = time_at(level)
        slip = slip_of(cand)
        if slip <= budget_m:
            ok = cand
            break
        if slip < best_slip:
            best, best_slip = cand, slip
        fail = level
    if ok is None:
        return best
    lo = level
    for _ in range(CARRY_BISECTIONS):
        mid = float(np.sqrt(lo * fail))
        cand = time_at(mid)
        if slip_of(cand) <= budget_m:
            ok, lo = cand, mid
        else:
            fail = mid
    return ok
