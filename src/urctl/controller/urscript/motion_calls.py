"""The URScript motion functions (see :mod:`.builtins` for the list): moves with blends,
servoj, speedj, speedl, stopj, stopl. Units m, rad, s."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from urctl.controller.motion import JointStop, MotionError, SpeedJ, nearest_ik, ramp
from urctl.controller.urscript.args import (
    REQ,
    Gen,
    bind,
    frames,
    num,
    physical,
    to_matrix,
    vec6,
)
from urctl.controller.urscript.interpreter import Interpreter, Pose, ScriptRuntimeError, ThreadState
from urctl.controller.urscript.moves import BlendMotion, SegmentMotion
from urctl.kinematics.fk import fk
from urctl.kinematics.jacobian import jacobian_space

Array = NDArray[np.float64]


# ---------------------------------------------------------------------- motion
def _wait_idle(prog: Any) -> Gen:
    while prog.busy_moving():
        yield


def _move(
    kind: str,
    name: str,
    spec: Any,
    it: Interpreter,
    th: ThreadState,
    args: list[Any],
    kwargs: dict[str, Any],
    line: int,
) -> Gen:
    prog = physical(it, name, line)
    vals = bind(name, spec, args, kwargs, line)
    target, a, v = vals[0], num(vals[1], "a", line), num(vals[2], "v", line)
    t = num(vals[3], "t", line) if name != "movep" else 0.0
    r = num(vals[-1], "r", line)
    if a <= 0 or v <= 0 or t < 0 or r < 0:
        raise ScriptRuntimeError(f"{name}(): a and v must be > 0, t and r >= 0", line)
    prog.claim(th, line)
    yield from _wait_idle(prog)
    q_ref = prog.q_cmd
    try:
        if kind == "joint":
            if isinstance(target, Pose):
                T = to_matrix(target, "the target", line) @ np.linalg.inv(prog.T_tool0_tcp)
                goal = nearest_ik(prog.model, T, q_ref)
            else:
                goal = vec6(target, "the target", line)
                if np.any(goal < prog.model.q_min) or np.any(goal > prog.model.q_max):
                    raise ScriptRuntimeError(f"{name}(): target outside the joint limits", line)
        elif isinstance(target, Pose):
            goal = to_matrix(target, "the target", line)
        else:
            goal = fk(prog.model, vec6(target, "the target", line)) @ prog.T_tool0_tcp
        seg = prog.start_move(kind, goal, v, a, t, r, line)
    except MotionError as exc:
        raise ScriptRuntimeError(f"{name}(): {exc}", line) from None
    while prog.running:
        cur = prog.motion
        if cur is None:
            return None
        if isinstance(cur, SegmentMotion) and cur.seg is seg:
            if cur.done or (r > 0 and cur.in_blend_zone):
                return None
        elif not isinstance(cur, BlendMotion) or cur.next_seg is not seg:
            return None
        yield
    return None


_MOVEJ = (("q", REQ), ("a", 1.4), ("v", 1.05), ("t", 0.0), ("r", 0.0))
_MOVEL = (("pose", REQ), ("a", 1.2), ("v", 0.25), ("t", 0.0), ("r", 0.0))
_MOVEP = (("pose", REQ), ("a", 1.2), ("v", 0.25), ("r", 0.0))


def movej(it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int) -> Gen:
    return _move("joint", "movej", _MOVEJ, it, th, args, kw, line)


def movel(it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int) -> Gen:
    return _move("cart", "movel", _MOVEL, it, th, args, kw, line)


def movep(it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int) -> Gen:
    return _move("cart", "movep", _MOVEP, it, th, args, kw, line)


def servoj(it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int) -> Gen:
    prog = physical(it, "servoj", line)
    spec = (
        ("q", REQ),
        ("a", 0.0),
        ("v", 0.0),
        ("t", 0.002),
        ("lookahead_time", 0.1),
        ("gain", 300.0),
    )
    q, _, _, t, look, gain = bind("servoj", spec, args, kw, line)
    target = vec6(q, "q", line)
    t = num(t, "t", line)
    if not (0.03 <= num(look, "lookahead_time", line) <= 0.2) or not (
        100 <= num(gain, "gain", line) <= 2000
    ):
        raise ScriptRuntimeError("servoj(): lookahead_time 0.03-0.2 s and gain 100-2000", line)
    if np.any(target < prog.model.q_min) or np.any(target > prog.model.q_max):
        raise ScriptRuntimeError("servoj(): target outside the joint limits", line)
    prog.claim(th, line)
    if prog.servo_target is None:
        prog.motion = None  # a running move ends when servoing starts
    prog.servo_target = target
    for _ in range(max(1, frames(prog, t))):
        yield


def speedj(it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int) -> Gen:
    prog = physical(it, "speedj", line)
    qd, a, t = bind("speedj", (("qd", REQ), ("a", REQ), ("t", 0.0)), args, kw, line)
    qd_v, a_v, t_v = vec6(qd, "qd", line), num(a, "a", line), num(t, "t", line)
    prog.claim(th, line)
    prog.servo_target = None
    if not isinstance(prog.motion, SpeedJ):
        prog.motion = SpeedJ(prog.q_cmd, prog.qd_cmd)
    s = prog.speed_scale()
    prog.motion.set(qd_v * s, max(a_v, 1e-6) * s * s)
    yield from _hold_speed(prog, t_v, SpeedJ)


def _hold_speed(prog: Any, t: float, kind: type[SpeedJ | SpeedL]) -> Gen:
    """A speedj/speedl call returns after ``t`` s, or with ``t`` 0 once the ``kind`` motion
    reached its velocity (or another motion replaced it)."""
    if t > 0:
        for _ in range(frames(prog, t)):
            yield
    else:
        while isinstance(prog.motion, kind) and not prog.motion.reached:
            yield


class SpeedL:
    """``speedl(xd, a)``: the TCP's linear and angular velocity (m/s, rad/s, in base) ramps
    to ``xd`` at ``a`` (m/s^2) and holds; joints by least squares on the space Jacobian."""

    def __init__(self, prog: Any) -> None:
        self.prog = prog
        self.q = prog.q_cmd.copy()
        self.xd = np.zeros(6)
        self.target = np.zeros(6)
        self.accel = 1.0
        self.done = False

    @property
    def reached(self) -> bool:
        """The TCP velocity is at its target."""
        return bool(np.allclose(self.xd, self.target))

    def step(self, dt: float) -> tuple[Array, Array]:
        self.xd = ramp(self.xd, self.target, self.accel * dt)
        prog = self.prog
        p = (fk(prog.model, self.q) @ prog.T_tool0_tcp)[:3, 3]
        w = self.xd[3:]
        twist = np.concatenate([self.xd[:3] - np.cross(w, p), w])
        qd = np.linalg.lstsq(jacobian_space(prog.model, self.q), twist, rcond=None)[0]
        if np.any(np.abs(qd) > prog.model.qd_max):
            raise MotionError("speedl: a joint would exceed its speed limit (singularity)")
        self.q = self.q + qd * dt
        return self.q.copy(), qd


def speedl(it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int) -> Gen:
    prog = physical(it, "speedl", line)
    xd, a, t, _ = bind(
        "speedl", (("xd", REQ), ("a", REQ), ("t", 0.0), ("aRot", 0.0)), args, kw, line
    )
    xd_v, a_v, t_v = vec6(xd, "xd", line), num(a, "a", line), num(t, "t", line)
    prog.claim(th, line)
    prog.servo_target = None
    if not isinstance(prog.motion, SpeedL):
        prog.motion = SpeedL(prog)
    s = prog.speed_scale()
    prog.motion.target = xd_v * s
    prog.motion.accel = max(a_v, 1e-6) * s * s
    yield from _hold_speed(prog, t_v, SpeedL)


def _stop(it: Interpreter, th: ThreadState, decel: float, linear: bool, line: int) -> Gen:
    prog = physical(it, "stopl" if linear else "stopj", line)
    if decel <= 0:
        raise ScriptRuntimeError("the deceleration must be > 0", line)
    prog.claim(th, line)
    qd = prog.qd_cmd
    if linear and np.any(qd):
        # a TCP deceleration: the stop takes |v_tcp| / a, every joint slowing together
        J = jacobian_space(prog.model, prog.q_cmd)
        p = (fk(prog.model, prog.q_cmd) @ prog.T_tool0_tcp)[:3, 3]
        tw = J @ qd
        v_tcp = float(np.linalg.norm(tw[:3] + np.cross(tw[3:], p)))
        duration = max(v_tcp / decel, prog.period)
        decel = float(np.max(np.abs(qd))) / duration
    prog.servo_target = None
    prog.pending_blend = 0.0
    prog.motion = JointStop(prog.q_cmd, qd, decel)
    while prog.motion is not None and prog.running:
        yield


def stopj(it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int) -> Gen:
    (a,) = bind("stopj", (("a", REQ),), args, kw, line)
    return _stop(it, th, num(a, "a", line), False, line)


def stopl(it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int) -> Gen:
    a, _ = bind("stopl", (("a", REQ), ("aRot", 0.0)), args, kw, line)
    return _stop(it, th, num(a, "a", line), True, line)
