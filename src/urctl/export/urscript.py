"""URScript programs from urctl's plans: one program that reproduces the planned motion on
the controller alone (no PC in the loop).

What each plan element becomes (units m, rad, s; poses UR pose vectors in ``base``):

==========================  ====================================================
plan element                URScript
==========================  ====================================================
tool, payload               ``set_tcp(p[...])``, ``set_payload(m, cog)`` at the top
joint leg (planned path)    ``movej(q, a, v, r)`` per vertex of the planned joint path
straight leg                ``movel(p[...], a, v, r)``
pen stroke / pen hop        ``movep(p[...], a, v, r)`` per point (constant tool speed)
pass-through waypoint       the move's ``r``: the plan's blend radius, cut to half the
                            adjacent moves (UR's overlap rule), halved until the run
                            of the program is collision-free (see :func:`export_items`)
gripper close / open        ``set_tool_digital_out(n, True/False)`` then ``sleep(dwell)``
pen down / up               ``set_tool_digital_out(n, True/False)``
every waypoint              a ``# name`` comment on its line
==========================  ====================================================

``a`` and ``v`` come from the plan's own timing on each leg: the fastest joint speed and
acceleration it reached there (movej: the leading joint, rad/s and rad/s^2), or the
fastest TCP speed and acceleration (movel/movep, m/s and m/s^2), so the program stays
within the limits the plan used.

The referee: the program is run on urctl's own URScript interpreter (the controller
emulator's, :mod:`urctl.controller.urscript`, with UR's blending) from the plan's start,
every commanded period is checked against the collision model (arm, tool, the held object
while the gripper holds it, the table and the scene's obstacles) and the straight segments
between periods are proven free; a blend that leaves the free corridor has its radius
halved, down to 0 (the arm then stops on the proven-free path's vertex). A program
longer than :data:`MAX_MOVES_PER_PROGRAM` moves is split into parts (see
:func:`split_items`).
"""

from __future__ import annotations

import socket
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from urctl.backends.ports import DASHBOARD_PORT, SECONDARY_PORT
from urctl.errors import BackendError, InvalidInputError, UrctlError
from urctl.kinematics.fk import fk
from urctl.models import URModel
from urctl.se3 import pose_to_vector

Array = NDArray[np.float64]

__all__ = [
    "MAX_MOVES_PER_PROGRAM",
    "ExportOptions",
    "ExportResult",
    "Item",
    "export_items",
    "render_program",
    "send_parts",
    "send_program",
    "split_items",
]

#: Moves per program part. UR's script manual gives no size limit for a program sent to
#: the script ports; it does say interpreter mode has "an upper limit" on the statements it
#: holds, and UR's own interpreter-mode example clears the interpreter after every 500
#: statements. Parts of 500 moves stay within both.
MAX_MOVES_PER_PROGRAM = 500
#: Radii smaller than this (m) are written as 0 (a stop).
MIN_RADIUS_M = 1e-4
#: Halvings of a colliding blend's radius before it is written as 0.
RADIUS_HALVINGS = 6


@dataclass
class Item:
    """One line of the program: a move, an output, a dwell or a payload change.

    ``kind``: ``movej`` (``q`` joints), ``movel``/``movep`` (``T`` TCP pose in base),
    ``out`` (tool output ``n`` to ``value``), ``sleep`` (``t`` s), ``payload`` (``mass``
    kg at ``cog`` m in tool0). ``r_plan`` is the plan's blend radius before refereeing."""

    kind: str
    name: str
    q: Array | None = None
    T: Array | None = None
    a: float = 0.0
    v: float = 0.0
    r: float = 0.0
    r_plan: float = 0.0
    n: int = 0
    value: bool = False
    t: float = 0.0
    mass: float = 0.0
    cog: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: The collision model counts a held object from this item on (True) or off (False).
    held: bool | None = None


@dataclass(frozen=True)
class ExportOptions:
    """Where the tool's signals go: the gripper closes on tool output ``gripper_output``
    (high = closed), the pen is down while tool output ``pen_output`` is high."""

    gripper_output: int = 0
    pen_output: int = 1
    name: str = "urctl_program"

    def __post_init__(self) -> None:
        for what, n in (("gripper_output", self.gripper_output), ("pen_output", self.pen_output)):
            if n not in (0, 1):
                raise InvalidInputError(f"{what} must be tool digital output 0 or 1, got {n!r}")


@dataclass
class ExportResult:
    """The program(s), what was written, and the referee's run of it."""

    parts: list[str]
    items: list[Item]
    duration_s: float  # the program's run time on urctl's interpreter (s)
    min_clearance_m: float
    blends: list[dict[str, Any]] = field(default_factory=list)
    halvings: int = 0

    @property
    def text(self) -> str:
        return self.parts[0] if len(self.parts) == 1 else "\n".join(self.parts)


def _num(x: float) -> str:
    return f"{x:.6f}".rstrip("0").rstrip(".") if abs(x) >= 1e-9 else "0"


def _vec(values: Any) -> str:
    return ", ".join(_num(float(v)) for v in values)


def _line(it: Item) -> str:
    r_down = np.floor(it.r * 1e6) / 1e6  # written rounded down: never above the overlap limit
    r = f", r={_num(r_down)}" if r_down > 0 else ""
    if it.kind == "movej":
        assert it.q is not None
        return f"movej([{_vec(it.q)}], a={_num(it.a)}, v={_num(it.v)}{r})"
    if it.kind in ("movel", "movep"):
        assert it.T is not None
        return f"{it.kind}(p[{_vec(pose_to_vector(it.T))}], a={_num(it.a)}, v={_num(it.v)}{r})"
    if it.kind == "out":
        return f"set_tool_digital_out({it.n}, {'True' if it.value else 'False'})"
    if it.kind == "sleep":
        return f"sleep({_num(it.t)})"
    if it.kind == "payload":
        return f"set_payload({_num(it.mass)}, [{_vec(it.cog)}])"
    raise InvalidInputError(f"unknown program item {it.kind!r}")  # pragma: no cover


def render_program(
    items: list[Item], name: str, T_tool0_tcp: Array, header: list[str] | None = None
) -> str:
    """The program text: ``def name():``, the TCP set first, one line per item with its
    waypoint's name as a comment, ``end``."""
    if not name.isidentifier():
        raise InvalidInputError(f"a program name must be an identifier, got {name!r}")
    lines = [f"def {name}():"]
    lines += [f"  # {h}" for h in header or []]
    lines.append(f"  set_tcp(p[{_vec(pose_to_vector(T_tool0_tcp))}])")
    for it in items:
        lines.append(f"  {_line(it)}  # {it.name}")
    lines.append("end")
    return "\n".join(lines) + "\n"


def split_items(items: list[Item], max_moves: int = MAX_MOVES_PER_PROGRAM) -> list[list[Item]]:
    """Cut ``items`` into parts of at most ``max_moves`` moves. A part ends after a move the
    arm stops at (no blend) where there is one in the part, else its last move's blend is
    dropped: the next part then starts at rest where the previous one ended."""
    parts: list[list[Item]] = []
    cur: list[Item] = []
    moves = 0
    last_stop = -1  # index in cur after which a cut needs no change
    for it in items:
        cur.append(it)
        if not it.kind.startswith("move"):
            continue
        moves += 1
        if it.r == 0.0:
            last_stop = len(cur)
        if moves >= max_moves:
            if last_stop <= 0:
                it.r = 0.0
                last_stop = len(cur)
            parts.append(cur[:last_stop])
            cur = cur[last_stop:]
            moves = sum(1 for x in cur if x.kind.startswith("move"))
            last_stop = max(
                (i + 1 for i, x in enumerate(cur) if x.kind.startswith("move") and x.r == 0.0),
                default=-1,
            )
    if cur:
        parts.append(cur)
    return parts


def _referee_run(items: list[Item], model: URModel, q0: Array, T_tool0_tcp: Array) -> Any:
    """Run the items on urctl's URScript interpreter from ``q0``."""
    from urctl.controller.urscript.offline import run_offline

    text = render_program(items, "referee", T_tool0_tcp)
    run = run_offline(text, model, q0, max_time_s=3600.0)
    if run.error is not None:
        raise UrctlError(f"the exported program does not run: {run.error}")
    return run


def _held_mask(items: list[Item], run: Any) -> NDArray[np.bool_]:
    """Per sample: whether the gripper holds the object then (between a grip output and
    the release, by the interpreter's output times)."""
    mask = np.zeros(len(run.t), dtype=bool)
    holding_from: float | None = None
    outs = [it for it in items if it.kind == "out"]
    for (t, _, _), it in zip(run.outputs, outs, strict=False):
        if it.held is True:
            holding_from = t
        elif it.held is False and holding_from is not None:
            mask |= (run.t >= holding_from) & (run.t <= t)
            holding_from = None
    if holding_from is not None:
        mask |= run.t >= holding_from
    return mask


def export_items(
    items: list[Item],
    model: URModel,
    q0: Array,
    T_tool0_tcp: Array,
    collision_free: Any,
    *,
    name: str = "urctl_program",
    header: list[str] | None = None,
    max_moves: int = MAX_MOVES_PER_PROGRAM,
) -> ExportResult:
    """Referee the items' blends and render the program.

    ``collision_free(Q, held) -> (ok, clearance_m)`` checks the commanded joint samples
    ``Q`` (N, 6) (the held object counted when ``held``); while it refuses the run, every
    blend radius is halved (at most :data:`RADIUS_HALVINGS` times, then 0). Each blend's
    deviation is the TCP's closest approach (m) to its waypoint in the referee's run."""
    halvings = 0
    while True:
        run = _referee_run(items, model, q0, T_tool0_tcp)
        held = _held_mask(items, run)
        ok_free, ok_held = True, True
        clear = np.inf
        if np.any(~held):
            ok_free, c1 = collision_free(run.q[~held], False)
            clear = min(clear, c1)
        if np.any(held):
            ok_held, c2 = collision_free(run.q[held], True)
            clear = min(clear, c2)
        if ok_free and ok_held:
            break
        if not any(it.r > 0 for it in items):
            raise UrctlError(
                "the exported program is not collision-free even without blends "
                f"(closest clearance {clear * 1000:.1f} mm): the plan's own path is not"
            )
        halvings += 1
        for it in items:
            if it.r > 0:
                it.r = 0.0 if halvings >= RADIUS_HALVINGS or it.r / 2 < MIN_RADIUS_M else it.r / 2
    P = np.asarray(fk(model, run.q) @ T_tool0_tcp)[:, :3, 3]
    blends = []
    first_item_line = 3  # the referee's program: def, set_tcp, then one line per item
    moves = [i for i, it in enumerate(items) if it.kind.startswith("move")]
    for n, i in enumerate(moves):
        it = items[i]
        if it.r_plan <= 0:
            continue
        # the blend happens while this move's line and the next move's line run
        nxt = moves[n + 1] if n + 1 < len(moves) else i
        span = (run.lines >= first_item_line + i) & (run.lines <= first_item_line + nxt)
        T_wp = it.T if it.T is not None else fk(model, np.asarray(it.q)) @ T_tool0_tcp
        p = np.asarray(T_wp)[:3, 3]
        d = np.linalg.norm(P[span] - p, axis=1) if np.any(span) else np.zeros(1)
        blends.append(
            {
                "waypoint": it.name,
                "move": it.kind,
                "r_plan_m": it.r_plan,
                "r_written_m": it.r,
                "deviation_m": float(d.min()),
            }
        )
    parts = [
        render_program(part, name if i == 0 else f"{name}_part{i + 1}", T_tool0_tcp, header)
        for i, part in enumerate(split_items(items, max_moves))
    ]
    return ExportResult(parts, items, float(run.duration_s), float(clear), blends, halvings)


def send_program(text: str, host: str, port: int = SECONDARY_PORT, timeout_s: float = 5.0) -> None:
    """Send one program to a controller's script port (30001-30003) and read what it answers
    (at least 79 bytes are read before closing when the port sends them, as UR's manual
    asks, so the connection closes in order)."""
    if port not in (30001, 30002, 30003):
        raise InvalidInputError(f"the script ports are 30001, 30002 and 30003, got {port}")
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as s:
            s.sendall(text.encode("ascii", "replace"))
            s.settimeout(0.5)
            try:
                got = 0
                while got < 79:
                    chunk = s.recv(4096)
                    if not chunk:
                        break
                    got += len(chunk)
            except OSError:
                pass
    except OSError as exc:
        raise BackendError(
            f"cannot send the program to {host}:{port}: {exc}; check that the controller is on "
            "and reachable, and that its script port is open"
        ) from None


def _program_state(host: str, timeout_s: float) -> str:
    """The dashboard server's ``programState`` answer (port 29999)."""
    with socket.create_connection((host, DASHBOARD_PORT), timeout=timeout_s) as s:
        f = s.makefile("rwb")
        f.readline()  # the banner
        f.write(b"programState\n")
        f.flush()
        return f.readline().decode(errors="replace").strip()


def send_parts(
    parts: list[str], host: str, port: int = SECONDARY_PORT, part_timeout_s: float = 600.0
) -> None:
    """Send the parts of a program one after another: each next part once the dashboard
    says the previous one has stopped (a program sent while one runs replaces it)."""
    import time

    for i, text in enumerate(parts):
        send_program(text, host, port)
        if i == len(parts) - 1:
            return
        deadline = time.monotonic() + part_timeout_s
        started = False
        while time.monotonic() < deadline:
            try:
                state = _program_state(host, 5.0)
            except OSError as exc:
                raise UrctlError(
                    f"cannot read the program state from {host}:{DASHBOARD_PORT}: {exc}"
                ) from None
            if state.startswith("PLAYING"):
                started = True
            elif started or time.monotonic() > deadline - part_timeout_s + 5.0:
                if state.startswith("STOPPED"):
                    break
            time.sleep(0.05)
        else:
            raise UrctlError(
                f"part {i + 1} of the program did not finish in {part_timeout_s:.0f} s"
            )
