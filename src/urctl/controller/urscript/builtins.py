"""The URScript functions urctl's controller runs (names, arguments and defaults as in UR's
script manual; units m, rad, s).

Motion: ``movej(q, a=1.4, v=1.05, t=0, r=0)``, ``movel(pose, a=1.2, v=0.25, t=0, r=0)``,
``movep(pose, a=1.2, v=0.25, r=0)``, ``servoj(q, a, v, t=0.002, lookahead_time=0.1,
gain=300)``, ``speedj(qd, a, t=0)``, ``speedl(xd, a, t=0)``, ``stopj(a)``, ``stopl(a)``.
Kinematics: ``get_actual_tcp_pose``, ``get_target_tcp_pose``, ``get_actual_joint_positions``,
``get_target_joint_positions``, ``get_forward_kin(q, tcp)``, ``get_inverse_kin(x, qnear,
maxPositionError, maxOrientationError, tcp)``, ``get_inverse_kin_has_solution``,
``pose_trans``, ``pose_inv``, ``pose_add``, ``pose_sub``, ``interpolate_pose``,
``point_dist``, ``set_tcp``, ``get_tcp_offset``, ``set_payload``, ``is_steady``.
I/O: ``set_digital_out``/``set_standard_digital_out`` (outputs 0-7),
``set_configurable_digital_out`` (0-7, bits 8-15), ``set_tool_digital_out`` (0-1, bits
16-17), the matching ``get_*_digital_out`` and ``get_*_digital_in`` (inputs are all low
unless a test sets them). Time and messages: ``sleep``, ``sync``, ``textmsg``, ``popup``
(logged; a blocking popup is not emulated). Math: ``sin cos tan asin acos atan atan2 sqrt
pow floor ceil d2r r2d norm``, ``get_list_length``, ``str_cat``, ``to_str``, ``to_num``,
``binary_list_to_integer``, ``integer_to_binary_list``.

A movej target may be a pose (inverse kinematics nearest the current joints) and a movel
target joint positions (forward kinematics), as the manual allows.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from urctl.controller.motion import MotionError, nearest_ik
from urctl.controller.urscript.args import (
    REQ,
    Gen,
    as_pose,
    bind,
    frames,
    num,
    physical,
    program_of,
    to_matrix,
    vec6,
)
from urctl.controller.urscript.interpreter import (
    Interpreter,
    Pose,
    ScriptRuntimeError,
    ThreadState,
    to_text,
)
from urctl.controller.urscript.motion_calls import (
    movej,
    movel,
    movep,
    servoj,
    speedj,
    speedl,
    stopj,
    stopl,
)
from urctl.kinematics.fk import fk

Array = NDArray[np.float64]


# ---------------------------------------------------------------------- time, messages
def sleep(it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int) -> Gen:
    (t,) = bind("sleep", (("t", REQ),), args, kw, line)
    t = num(t, "t", line)
    if t < 0:
        raise ScriptRuntimeError("sleep(): t must be >= 0", line)
    for _ in range(frames(physical(it, "sleep", line), t)):
        yield


def sync(it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int) -> Gen:
    bind("sync", (), args, kw, line)
    physical(it, "sync", line)
    yield


def textmsg(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> None:
    s1, s2 = bind("textmsg", (("s1", REQ), ("s2", "")), args, kw, line)
    program_of(it).message("textmsg", to_text(s1) + to_text(s2))


def popup(it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int) -> None:
    spec = (
        ("s", REQ),
        ("title", "Popup"),
        ("warning", False),
        ("error", False),
        ("blocking", False),
    )
    s, title, _, _, _ = bind("popup", spec, args, kw, line)
    program_of(it).message("popup", f"{to_text(title)}: {to_text(s)}")


# ---------------------------------------------------------------------- I/O
def _number(n: Any, count: int, what: str, line: int) -> int:
    """``n`` when it is an I/O number 0 to ``count - 1``; else a runtime error: ``what``
    must be 0-(count - 1)."""
    if not isinstance(n, int) or isinstance(n, bool) or not 0 <= n < count:
        raise ScriptRuntimeError(f"{what} must be 0-{count - 1}", line)
    return n


def _out(first_bit: int, count: int, name: str) -> Any:
    def f(it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int) -> None:
        n, b = bind(name, (("n", REQ), ("b", REQ)), args, kw, line)
        n = _number(n, count, f"{name}(): output number", line)
        program_of(it).hooks["digital_out"](first_bit + n, bool(Interpreter.truth(b, line)))

    return f


def _get_out(first_bit: int, count: int, name: str) -> Any:
    def f(it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int) -> bool:
        (n,) = bind(name, (("n", REQ),), args, kw, line)
        n = _number(n, count, f"{name}(): number", line)
        return bool(program_of(it).hooks["digital_out_bits"]() >> (first_bit + n) & 1)

    return f


def _get_in(first: int, count: int, name: str) -> Any:
    def f(it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int) -> bool:
        (n,) = bind(name, (("n", REQ),), args, kw, line)
        n = _number(n, count, f"{name}(): input number", line)
        return bool(program_of(it).digital_in[first + n])

    return f


# ---------------------------------------------------------------------- kinematics
def _tcp_of(prog: Any, tcp: Any, line: int) -> Array:
    return prog.T_tool0_tcp if tcp is None else to_matrix(tcp, "tcp", line)


def _tcp_pose(name: str, target: bool) -> Any:
    """``get_actual_tcp_pose()`` (of the measured joints) or ``get_target_tcp_pose()`` (of
    the commanded ones): the TCP pose in base."""

    def f(it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int) -> Pose:
        bind(name, (), args, kw, line)
        prog = program_of(it)
        q = prog.q_cmd if target else prog.q_meas
        return as_pose(fk(prog.model, q) @ prog.T_tool0_tcp)

    return f


def _joint_positions(name: str, target: bool) -> Any:
    """``get_actual_joint_positions()`` (measured) or ``get_target_joint_positions()``
    (commanded): the joint angles (rad)."""

    def f(
        it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
    ) -> list[float]:
        bind(name, (), args, kw, line)
        prog = program_of(it)
        return [float(x) for x in (prog.q_cmd if target else prog.q_meas)]

    return f


def get_forward_kin(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> Pose:
    prog = program_of(it)
    q, tcp = bind("get_forward_kin", (("q", None), ("tcp", None)), args, kw, line)
    qv = prog.q_meas if q is None else vec6(q, "q", line)
    return as_pose(fk(prog.model, qv) @ _tcp_of(prog, tcp, line))


_IK_SPEC = (
    ("x", REQ),
    ("qnear", None),
    ("maxPositionError", 1e-10),
    ("maxOrientationError", 1e-10),
    ("tcp", None),
)


def _ik(it: Interpreter, args: list[Any], kw: dict[str, Any], line: int, name: str) -> Array:
    prog = program_of(it)
    x, qnear, _, _, tcp = bind(name, _IK_SPEC, args, kw, line)
    ref = prog.q_meas if qnear is None else vec6(qnear, "qnear", line)
    T = to_matrix(x, "x", line) @ np.linalg.inv(_tcp_of(prog, tcp, line))
    return nearest_ik(prog.model, T, ref)


def get_inverse_kin(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> list[float]:
    try:
        return [float(v) for v in _ik(it, args, kw, line, "get_inverse_kin")]
    except MotionError:
        raise ScriptRuntimeError(
            "get_inverse_kin(): the pose has no inverse kinematics solution", line
        ) from None


def get_inverse_kin_has_solution(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> bool:
    try:
        _ik(it, args, kw, line, "get_inverse_kin_has_solution")
    except MotionError:
        return False
    return True


def pose_trans(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> Pose:
    a, b = bind("pose_trans", (("p_from", REQ), ("p_from_to", REQ)), args, kw, line)
    return as_pose(to_matrix(a, "p_from", line) @ to_matrix(b, "p_from_to", line))


def pose_inv(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> Pose:
    (a,) = bind("pose_inv", (("p_from", REQ),), args, kw, line)
    return as_pose(np.asarray(np.linalg.inv(to_matrix(a, "p_from", line)), dtype=np.float64))


def _pose(R: Array, p: Array) -> Pose:
    """The pose of rotation ``R`` and position ``p`` (m)."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return as_pose(T)


def pose_add(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> Pose:
    """Position added, rotations composed (p_3.R = p_1.R * p_2.R)."""
    a, b = bind("pose_add", (("p_1", REQ), ("p_2", REQ)), args, kw, line)
    A1, B1 = to_matrix(a, "p_1", line), to_matrix(b, "p_2", line)
    return _pose(A1[:3, :3] @ B1[:3, :3], A1[:3, 3] + B1[:3, 3])


def pose_sub(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> Pose:
    """Position subtracted, p_3.R = p_1.R * inv(p_2.R)."""
    a, b = bind("pose_sub", (("p_to", REQ), ("p_from", REQ)), args, kw, line)
    A1, B1 = to_matrix(a, "p_to", line), to_matrix(b, "p_from", line)
    return _pose(A1[:3, :3] @ B1[:3, :3].T, A1[:3, 3] - B1[:3, 3])


def interpolate_pose(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> Pose:
    from urctl.se3 import so3_exp, so3_log

    a, b, alpha = bind(
        "interpolate_pose", (("p_from", REQ), ("p_to", REQ), ("alpha", REQ)), args, kw, line
    )
    A1, B1, f = to_matrix(a, "p_from", line), to_matrix(b, "p_to", line), num(alpha, "alpha", line)
    R = A1[:3, :3] @ so3_exp(f * so3_log(A1[:3, :3].T @ B1[:3, :3]))
    return _pose(R, A1[:3, 3] + f * (B1[:3, 3] - A1[:3, 3]))


def point_dist(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> float:
    a, b = bind("point_dist", (("p_from", REQ), ("p_to", REQ)), args, kw, line)
    return float(np.linalg.norm(vec6(a, "p_from", line)[:3] - vec6(b, "p_to", line)[:3]))


def set_tcp(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> None:
    (pose,) = bind("set_tcp", (("pose", REQ),), args, kw, line)
    prog = program_of(it)
    prog.T_tool0_tcp = to_matrix(pose, "pose", line)
    prog.tcp_offset = [float(v) for v in pose]
    hook = prog.hooks.get("set_tcp")
    if hook is not None:
        hook(prog.tcp_offset)


def get_tcp_offset(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> Pose:
    bind("get_tcp_offset", (), args, kw, line)
    return Pose(program_of(it).tcp_offset)


def set_payload(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> None:
    m, cog = bind("set_payload", (("m", REQ), ("cog", None)), args, kw, line)
    mass = num(m, "m", line)
    if mass < 0:
        raise ScriptRuntimeError("set_payload(): the mass must be >= 0 kg", line)
    center = [0.0, 0.0, 0.0] if cog is None else [num(c, "cog", line) for c in cog]
    program_of(it).payload = (mass, center)


def is_steady(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> bool:
    bind("is_steady", (), args, kw, line)
    prog = program_of(it)
    return prog.motion is None and prog.servo_target is None and not np.any(prog.qd_cmd)


# ---------------------------------------------------------------------- math, lists, strings
def _math1(fn: Any, name: str) -> Any:
    def f(it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int) -> Any:
        (x,) = bind(name, (("f", REQ),), args, kw, line)
        try:
            return fn(num(x, name + "()'s argument", line))
        except (ValueError, OverflowError):
            raise ScriptRuntimeError(f"{name}(): argument {x} out of its domain", line) from None

    return f


def _pow(it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int) -> float:
    b, e = bind("pow", (("base", REQ), ("exponent", REQ)), args, kw, line)
    try:
        return float(math.pow(num(b, "base", line), num(e, "exponent", line)))
    except (ValueError, OverflowError):
        raise ScriptRuntimeError("pow(): result undefined", line) from None


def _atan2(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> float:
    y, x = bind("atan2", (("y", REQ), ("x", REQ)), args, kw, line)
    return math.atan2(num(y, "y", line), num(x, "x", line))


def _norm(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> float:
    (a,) = bind("norm", (("a", REQ),), args, kw, line)
    if isinstance(a, list):
        return float(np.linalg.norm([num(x, "norm()'s list", line) for x in a]))
    return abs(num(a, "norm()'s argument", line))


def _list(v: Any, name: str, line: int) -> list[Any]:
    """``v`` when it is a list; else a runtime error of ``name()``."""
    if not isinstance(v, list):
        raise ScriptRuntimeError(f"{name}(): the argument must be a list", line)
    return v


def _length(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> int:
    (v,) = bind("get_list_length", (("v", REQ),), args, kw, line)
    return len(_list(v, "get_list_length", line))


def _str_cat(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> str:
    a, b = bind("str_cat", (("op1", REQ), ("op2", REQ)), args, kw, line)
    return to_text(a) + to_text(b)


def _to_str(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> str:
    (a,) = bind("to_str", (("val", REQ),), args, kw, line)
    return to_text(a)


def _to_num(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> float | int:
    (s,) = bind("to_num", (("str", REQ),), args, kw, line)
    try:
        return int(s) if str(s).strip().lstrip("-").isdigit() else float(s)
    except ValueError:
        raise ScriptRuntimeError(f"to_num(): {s!r} is not a number", line) from None


def _bits_to_int(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> int:
    (lst,) = bind("binary_list_to_integer", (("l", REQ),), args, kw, line)
    bits = _list(lst, "binary_list_to_integer", line)
    return sum(1 << i for i, b in enumerate(bits) if Interpreter.truth(b, line))


def _int_to_bits(
    it: Interpreter, th: ThreadState, args: list[Any], kw: dict[str, Any], line: int
) -> list[bool]:
    (x,) = bind("integer_to_binary_list", (("x", REQ),), args, kw, line)
    n = int(num(x, "x", line))
    return [bool(n >> i & 1) for i in range(32)]


BUILTINS: dict[str, Any] = {
    "movej": movej,
    "movel": movel,
    "movep": movep,
    "servoj": servoj,
    "speedj": speedj,
    "speedl": speedl,
    "stopj": stopj,
    "stopl": stopl,
    "sleep": sleep,
    "sync": sync,
    "textmsg": textmsg,
    "popup": popup,
    "set_digital_out": _out(0, 8, "set_digital_out"),
    "set_standard_digital_out": _out(0, 8, "set_standard_digital_out"),
    "set_configurable_digital_out": _out(8, 8, "set_configurable_digital_out"),
    "set_tool_digital_out": _out(16, 2, "set_tool_digital_out"),
    "get_digital_out": _get_out(0, 8, "get_digital_out"),
    "get_standard_digital_out": _get_out(0, 8, "get_standard_digital_out"),
    "get_configurable_digital_out": _get_out(8, 8, "get_configurable_digital_out"),
    "get_tool_digital_out": _get_out(16, 2, "get_tool_digital_out"),
    "get_digital_in": _get_in(0, 8, "get_digital_in"),
    "get_standard_digital_in": _get_in(0, 8, "get_standard_digital_in"),
    "get_configurable_digital_in": _get_in(8, 8, "get_configurable_digital_in"),
    "get_tool_digital_in": _get_in(16, 2, "get_tool_digital_in"),
    "get_actual_tcp_pose": _tcp_pose("get_actual_tcp_pose", target=False),
    "get_target_tcp_pose": _tcp_pose("get_target_tcp_pose", target=True),
    "get_actual_joint_positions": _joint_positions("get_actual_joint_positions", target=False),
    "get_target_joint_positions": _joint_positions("get_target_joint_positions", target=True),
    "get_forward_kin": get_forward_kin,
    "get_inverse_kin": get_inverse_kin,
    "get_inverse_kin_has_solution": get_inverse_kin_has_solution,
    "pose_trans": pose_trans,
    "pose_inv": pose_inv,
    "pose_add": pose_add,
    "pose_sub": pose_sub,
    "interpolate_pose": interpolate_pose,
    "point_dist": point_dist,
    "set_tcp": set_tcp,
    "get_tcp_offset": get_tcp_offset,
    "set_payload": set_payload,
    "is_steady": is_steady,
    "sin": _math1(math.sin, "sin"),
    "cos": _math1(math.cos, "cos"),
    "tan": _math1(math.tan, "tan"),
    "asin": _math1(math.asin, "asin"),
    "acos": _math1(math.acos, "acos"),
    "atan": _math1(math.atan, "atan"),
    "sqrt": _math1(math.sqrt, "sqrt"),
    "floor": _math1(math.floor, "floor"),
    "ceil": _math1(math.ceil, "ceil"),
    "d2r": _math1(math.radians, "d2r"),
    "r2d": _math1(math.degrees, "r2d"),
    "atan2": _atan2,
    "pow": _pow,
    "norm": _norm,
    "get_list_length": _length,
    "str_cat": _str_cat,
    "to_str": _to_str,
    "to_num": _to_num,
    "binary_list_to_integer": _bits_to_int,
    "integer_to_binary_list": _int_to_bits,
}
