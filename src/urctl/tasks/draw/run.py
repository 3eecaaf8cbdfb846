"""Drawing execution: a planned drawing (strokes in mm on the paper) drawn by the robot.

Sequence: the chosen scheme brings the pen above the first stroke and lowers it; every
stroke is then drawn as one time-optimal piece (its corners rounded within
``blend_tol_m``, :mod:`urctl.tasks.draw.motion`), and the pen lift, the pen-up travel and
the lowering onto the next stroke are one blended hop, also time-optimal: no full stop but
at the first and last point of each stroke (reached exactly) and at a stroke's cusps. The
joint speed (times the speed fraction) and acceleration limits decide the speed; the pen
speed ``pen_speed`` and the pen-up speed ``travel_speed`` are upper bounds. A hop whose
curve would touch something becomes lift, planned transfer, lower. The same scheme follows
every piece: ``ik`` solves IK at each control step choosing the solution nearest the
previous one (no branch flips mid-stroke), ``rr``/``dls`` track the moving goal with
feed-forward.

The pen is sprung (in simulation a 15 mm spring): the TCP is the free tip, and strokes are
commanded ``press_m`` below the paper surface so the tip stays in contact.

Resuming: ``first_stroke`` skips strokes already drawn (see :mod:`urctl.tasks.draw.session`).
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from urctl import se3
from urctl.backends.base import Robot, SupportsContacts, SupportsPaper
from urctl.collision import DEFAULT_MARGINS, Margins, Scene
from urctl.control.loop import Controller, ControllerConfig, MoveResult, Observer
from urctl.control.params import ControlParams
from urctl.control.results import EventCallback, fault_report
from urctl.errors import ControlError, InvalidInputError, UrctlError
from urctl.kinematics.ik import ik
from urctl.kinematics.select import nearest_equivalent
from urctl.tasks.draw.motion import (
    PenLimits,
    PenPath,
    PenPiece,
    blend_polyline,
    hop_points,
    joint_path,
    smooth_polyline,
)
from urctl.tasks.draw.settings import (
    DrawSettings,
)

Array = NDArray[np.float64]

__all__ = [
    "DrawReport",
    "DrawRunOptions",
    "DrawSettings",
    "check_drawing",
    "run_drawing",
    "trace_deviation_m",
]

#: A stroke starts gently: its acceleration limit ramps up over this first length (m), so
#: the sprung tip, just landed, does not skip on the paper.
START_TAPER_M = 0.001
#: The pen pieces are timed at this fraction of the joint speed limit (the safety filter
#: clips at the limit itself; the margin covers the period's sampling of the curve).
TOPP_SPEED_MARGIN = 0.95

#: Downward tool rotation for the pen relative to the paper frame: tool z = -paper z.
R_PAPER_TCP = np.diag([1.0, -1.0, -1.0])


@dataclass
class DrawReport:
    method: str
    model: str
    backend: str
    success: bool
    strokes: int
    strokes_done: int
    first_stroke: int
    points: int
    pen_down_length_m: float
    pen_up_travel_m: float
    plan_time_s: float
    drawing_time_s: float
    wall_time_s: float
    max_path_deviation_m: float | None
    max_tracking_error_m: float
    max_joint_speed_ratio: float
    min_table_clearance_m: float
    #: control periods in contact (the backend's contact model); None: not measured (no
    #: contact model: the kinematic backend, the real robot)
    collisions: int | None
    message: str = ""
    collision_detail: dict[str, int] | None = None
    fault: dict[str, Any] | None = None
    stroke_windows: list[tuple[int, float, float]] = field(default_factory=list)
    moves: list[MoveResult] = field(default_factory=list, repr=False)
    #: robot time (s) with the pen down (strokes), up (hops, lifts, lowerings), and in
    #: other moves (the approach, planned transfers: stops, settling)
    pen_down_time_s: float = 0.0
    pen_up_time_s: float = 0.0
    other_time_s: float = 0.0
    #: the time-optimal duration (s) of the pen pieces drawn under the limits (the
    #: planner's lower bound on them; the run adds up to one control period per piece)
    planned_time_s: float = 0.0
    #: the timed pen pieces drawn (strokes, hops, lifts, lowerings), in order
    pieces: list[PenPiece] = field(default_factory=list, repr=False)
    #: the joint acceleration bound (rad/s^2) the pen motion was timed at, and the model's
    #: planning value ``qdd_max`` (the approach and planned transfers use that one)
    joint_accel_limit: float = 0.0
    model_qdd_max: float = 0.0
    #: largest commanded joint acceleration over one control period (second difference of
    #: the streamed joint commands / period^2) during the pen pieces, over
    #: ``joint_accel_limit``
    max_joint_accel_ratio: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "task": "draw",
            "method": self.method,
            "model": self.model,
            "backend": self.backend,
            "success": self.success,
            "strokes": self.strokes,
            "strokes_done": self.strokes_done,
            "first_stroke": self.first_stroke,
            "points": self.points,
            "pen_down_length_m": self.pen_down_length_m,
            "pen_up_travel_m": self.pen_up_travel_m,
            "plan_time_s": self.plan_time_s,
            "drawing_time_s": self.drawing_time_s,
            "wall_time_s": self.wall_time_s,
            "max_path_deviation_m": self.max_path_deviation_m,
            "max_tracking_error_m": self.max_tracking_error_m,
            "max_joint_speed_ratio": self.max_joint_speed_ratio,
            "min_table_clearance_m": self.min_table_clearance_m,
            "collisions": self.collisions,
            "time_split_s": {
                "pen_down": self.pen_down_time_s,
                "pen_up": self.pen_up_time_s,
                "other": self.other_time_s,
                "pen_pieces_lower_bound": self.planned_time_s,
            },
            "joint_accel_limit_rad_s2": self.joint_accel_limit,
            "model_qdd_max_rad_s2": self.model_qdd_max,
            "max_joint_accel_ratio": self.max_joint_accel_ratio,
            "collision_detail": self.collision_detail,
            "message": self.message,
            "fault": self.fault,
        }


def _paper_points(stroke_mm: Array, T_base_paper: Array, z_m: float) -> Array:
    p = np.zeros((len(stroke_mm), 3))
    p[:, :2] = np.asarray(stroke_mm, float)[:, :2] * 1e-3
    p[:, 2] = z_m
    return p @ T_base_paper[:3, :3].T + T_base_paper[:3, 3]


def _pose(p: Array, R: Array) -> Array:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def check_drawing(
    controller: Controller, strokes: list[Array], T_base_paper: Array, lift_m: float
) -> None:
    """Refuse before motion if any stroke point (at the paper and at the lift height) is
    unreachable or unsafe; names the stroke and point."""
    R = T_base_paper[:3, :3] @ R_PAPER_TCP
    for k, s in enumerate(strokes):
        pts = _paper_points(s, T_base_paper, 0.0)
        # Corners of the stroke's bounding box plus its ends cover the reach check cheaply.
        idx = sorted(
            {
                0,
                len(s) - 1,
                int(np.argmin(s[:, 0])),
                int(np.argmax(s[:, 0])),
                int(np.argmin(s[:, 1])),
                int(np.argmax(s[:, 1])),
            }
        )
        for i in idx:
            for z in (0.0, lift_m):
                p = pts[i] + z * T_base_paper[:3, 2]
                try:
                    controller.check_goal(_pose(p, R), f"stroke {k} point {i}")
                except UrctlError as exc:
                    raise type(exc)(f"the drawing does not fit the workspace: {exc}") from None


def trace_deviation_m(
    trace_xy_m: Array,
    trace_t: Array,
    strokes_mm: list[Array],
    windows: list[tuple[int, float, float]],
) -> float | None:
    """Largest distance (m) of recorded pen-down points from the stroke being drawn at that
    time (point-to-polyline distance in the paper plane). ``None`` without a trace."""
    if len(trace_xy_m) == 0:
        return None
    worst = 0.0
    for k, t0, t1 in windows:
        sel = (trace_t >= t0) & (trace_t <= t1)
        if not np.any(sel):
            continue
        P = trace_xy_m[sel]
        S = np.asarray(strokes_mm[k], float) * 1e-3
        if len(S) == 1:
            d = np.linalg.norm(P - S[0], axis=1)
        else:
            A = S[:-1]
            B = S[1:]
            AB = B - A
            L2 = np.maximum(np.einsum("ij,ij->i", AB, AB), 1e-18)
            AP = P[:, None, :] - A[None, :, :]
            u = np.clip(np.einsum("nij,ij->ni", AP, AB) / L2, 0.0, 1.0)
            C = A[None] + u[..., None] * AB[None]
            d = np.min(np.linalg.norm(P[:, None, :] - C, axis=2), axis=1)
        worst = max(worst, float(np.max(d)))
    return worst


@dataclass(frozen=True)
class DrawRunOptions:
    """How :func:`run_drawing` runs, besides what it draws.

    Attributes:
        first_stroke: the first stroke to draw (a resumed drawing starts later).
        observer: gets every control period's state (viewer, log).
        on_stroke: ``on_stroke(k, n)`` before stroke ``k`` of ``n``.
        on_event: ``on_event(kind, data)`` for pen_down, pen_up, stroke_done and fault.
        plan_time_s: the planning time (s) to report.
        scene: obstacles to keep clear of (None: the table only).
        margins: clearances kept from the table, the obstacles and between links.
    """

    first_stroke: int = 0
    observer: Observer | None = None
    on_stroke: Callable[[int, int], None] | None = None
    on_event: EventCallback | None = None
    plan_time_s: float = 0.0
    scene: Scene | None = None
    margins: Margins = DEFAULT_MARGINS


def run_drawing(
    robot: Robot,
    strokes_mm: list[Array],
    T_base_paper: Array,
    method: str,
    settings: DrawSettings | None = None,
    params: ControlParams | None = None,
    options: DrawRunOptions | None = None,
) -> DrawReport:
    """Draw ``strokes_mm`` (paper frame, mm, in drawing order) from
    ``options.first_stroke`` on, keeping ``options.margins`` from the table, the obstacles
    and between links."""
    settings = settings or DrawSettings()
    params = params or ControlParams()
    opt = options or DrawRunOptions()
    T_base_paper = se3.validate_pose(T_base_paper, "T_base_paper")
    if not strokes_mm:
        raise InvalidInputError("nothing to draw: the plan has no strokes")
    if not (0 <= opt.first_stroke < len(strokes_mm)):
        raise InvalidInputError(
            f"first stroke {opt.first_stroke} is outside 0..{len(strokes_mm) - 1}"
        )
    robot.set_tool(settings.tool)
    config = ControllerConfig(
        tool=settings.tool,
        tcp_margin_m=-(settings.press_m + 0.002),
        observer=opt.observer,
        scene=opt.scene,
        margins=opt.margins,
    )
    ctl = Controller(robot, method, params, config=config)
    check_drawing(ctl, strokes_mm[opt.first_stroke :], T_base_paper, settings.lift_m)
    run = _PenRun(ctl, settings, T_base_paper, opt)
    run.draw(strokes_mm)
    return run.report(method, strokes_mm)


class _PenRun:
    """One drawing in progress on a controller: the pen pieces it times and runs, the
    moves' results, the strokes' time windows and the time split."""

    def __init__(
        self, ctl: Controller, settings: DrawSettings, T_base_paper: Array, opt: DrawRunOptions
    ) -> None:
        self.ctl, self.robot, self.settings, self.opt = ctl, ctl.robot, settings, opt
        self.T_base_paper = T_base_paper
        self.R = T_base_paper[:3, :3] @ R_PAPER_TCP
        self.up = T_base_paper[:3, 2]
        self.wall0 = time.perf_counter()
        self.t0 = self.robot.time
        self.results: list[MoveResult] = []
        self.windows: list[tuple[int, float, float]] = []
        self.message = ""
        self.success = True
        self.done = opt.first_stroke
        self.fault: dict[str, Any] | None = None
        model = self.robot.model
        self.v_joint = TOPP_SPEED_MARGIN * ctl.params.speed_fraction * model.qd_max
        self.a_joint = (
            model.qdd_max if settings.joint_accel is None else np.full(6, settings.joint_accel)
        )
        self.timing = {"pen_down": 0.0, "pen_up": 0.0, "other": 0.0, "planned": 0.0}
        self.pieces: list[PenPiece] = []

    def emit(self, kind: str, **data: Any) -> None:
        if self.opt.on_event:
            self.opt.on_event(kind, {"t": self.robot.time, **data})

    def nearest(self, T: Array, q: Array) -> Array:
        return self.ctl.router.nearest_ik(T @ self.ctl.kin.T_tcp_tool0, q)

    def joints_at(self, P: Array, q_ref: Array) -> Array:
        """The controller's nearest IK solution (Router.nearest_ik), for many points."""
        ctl = self.ctl
        T = np.zeros((len(P), 4, 4))
        T[:, :3, :3] = self.R
        T[:, :3, 3] = P
        T[:, 3, 3] = 1.0
        sols = ik(ctl.model, T @ ctl.kin.T_tcp_tool0, q_ref)
        cand = nearest_equivalent(sols, q_ref[:, None, :], ctl.model.q_min, ctl.model.q_max)
        dist = np.sum((cand - q_ref[:, None, :]) ** 2, axis=-1)
        dist = np.where(np.isfinite(dist), dist, np.inf)
        k = np.argmin(dist, axis=1)
        out = cand[np.arange(len(P)), k]
        if not np.all(np.isfinite(out)):
            raise ControlError("the pen path leaves the reachable workspace")
        return out

    def piece(
        self, kind: str, P: Array, stops: NDArray[np.bool_], v_tool: float, taper: float = 0.0
    ) -> PenPiece:
        q = joint_path(P, self.R, self.ctl.q_cmd, self.nearest)
        start = START_TAPER_M if kind == "stroke" else 0.0
        return PenPiece.timed(
            kind,
            PenPath(P, stops, self.R, q),
            PenLimits(self.v_joint, self.a_joint, v_tool),
            taper,
            start,
            servo_dt=self.ctl.dt,
            joints_at=self.joints_at,
        )

    def clear(self, pc: PenPiece) -> bool:
        chk = self.ctl.collision
        return chk is None or bool(np.all(chk.clearance(pc.q) >= 0.0))

    def run_piece(self, pc: PenPiece, name: str, bucket: str) -> MoveResult:
        t_start = self.robot.time
        res = self.ctl.require(self.ctl.follow(pc, name=name, settle=False))
        self.results.append(res)
        self.timing[bucket] += self.robot.time - t_start
        self.timing["planned"] += pc.duration
        self.pieces.append(pc)
        return res

    def vertical(self, a: Array, b: Array, kind: str) -> PenPiece:
        P, stops = blend_polyline(np.array([a, b]), self.settings.blend_tol_m)
        return self.piece(kind, P, stops, self.settings.travel_speed)

    def move_other(self, T_goal: Array, name: str) -> None:
        t_start = self.robot.time
        res = self.ctl.require(self.ctl.move_to(T_goal, name=name))
        self.results.append(res)
        self.timing["other"] += self.robot.time - t_start

    def lift(self, p: Array, name: str) -> None:
        """The pen straight up from ``p`` to the lift height."""
        st = self.settings
        self.run_piece(
            self.vertical(p, p + (st.lift_m + st.press_m) * self.up, "lift"), name, "pen_up"
        )

    def draw(self, strokes_mm: list[Array]) -> None:
        """Every stroke from the first on (a fault ends the run: it is reported)."""
        st = self.settings
        prev_end: Array | None = None
        try:
            for k in range(self.opt.first_stroke, len(strokes_mm)):
                if self.opt.on_stroke:
                    self.opt.on_stroke(k, len(strokes_mm))
                s = np.asarray(strokes_mm[k], float)
                pts = _paper_points(s, self.T_base_paper, 0.0) - st.press_m * self.up
                self.to_stroke(k, pts[0], prev_end)
                self.stroke(k, pts)
                prev_end = pts[-1]
                self.done = k + 1
            if prev_end is not None:
                self.lift(prev_end, f"pen up {self.done - 1}")
        except UrctlError as exc:
            self.success = False
            self.message = f"stroke {self.done}: {exc}"
            self.fault = fault_report(exc, self.robot, self.opt.on_event)

    def to_stroke(self, k: int, start: Array, prev_end: Array | None) -> None:
        """The pen from the previous stroke's end (or wherever it is) onto ``start``: one
        hop when it is clear, else up, a planned transfer, and down."""
        st = self.settings
        above = _pose(start + (st.lift_m + st.press_m) * self.up, self.R)
        hop: PenPiece | None = None
        if prev_end is not None:
            H, t_max = hop_points(prev_end, start, self.up, st.lift_m, st.press_m)
            Hd, stops = blend_polyline(H, np.inf, t_max)
            hop = self.piece("hop", Hd, stops, st.travel_speed)
            if not self.clear(hop):
                hop = None
        if hop is not None:
            self.run_piece(hop, f"hop to stroke {k}", "pen_up")
            return
        if prev_end is not None:  # the hop would touch something: a planned transfer
            self.lift(prev_end, f"pen up {k - 1}")
            self.move_other(above, f"travel to stroke {k} (planned)")
        else:
            # Where the robot stopped (e.g. a resumed drawing), the pen may still touch
            # the paper: lift it straight up first so it never drags.
            T_now = self.ctl.tcp_pose(self.ctl.q_cmd)
            h = float((T_now[:3, 3] - self.T_base_paper[:3, 3]) @ self.up)
            if h < st.lift_m - 1e-4 and h > -0.02:
                T_up = T_now.copy()
                T_up[:3, 3] += (st.lift_m - h) * self.up
                self.run_piece(
                    self.vertical(T_now[:3, 3], T_up[:3, 3], "lift"), "lift pen", "pen_up"
                )
            self.move_other(above, f"approach stroke {k}")
        self.run_piece(self.vertical(above[:3, 3], start, "lower"), f"pen down {k}", "pen_up")

    def stroke(self, k: int, pts: Array) -> None:
        """Stroke ``k`` with the pen down, through ``pts`` (base, m, at the press depth)."""
        st = self.settings
        self.emit("pen_down", stroke=k)
        t_start = self.robot.time
        P, stops = smooth_polyline(pts, st.blend_tol_m)
        self.run_piece(
            self.piece("stroke", P, stops, st.pen_speed, st.end_taper_m), f"stroke {k}", "pen_down"
        )
        self.windows.append((k, t_start, self.robot.time))
        self.emit("pen_up", stroke=k)
        self.emit("stroke_done", stroke=k)

    def deviation(self, strokes_mm: list[Array]) -> float | None:
        """The drawn line's largest distance from the strokes (the pen trace's where the
        backend has one, else the measured TCP's while down); None before any stroke."""
        robot, windows = self.robot, self.windows
        deviation = None
        if isinstance(robot, SupportsPaper):
            tr = robot.pen_trace()  # type: ignore[attr-defined]
            if len(tr) and windows:
                deviation = trace_deviation_m(tr.points[:, :2], tr.time_s, strokes_mm, windows)
        if deviation is None and windows:
            # No contact model: deviation of the measured TCP from the stroke while down.
            deviation = _tcp_deviation(
                self.ctl, self.results, strokes_mm, windows, self.T_base_paper
            )
        return deviation

    def report(self, method: str, strokes_mm: list[Array]) -> DrawReport:
        robot, results = self.robot, self.results
        collisions = robot.collisions() if isinstance(robot, SupportsContacts) else None
        deviation = self.deviation(strokes_mm)
        down_len = sum(
            float(np.sum(np.linalg.norm(np.diff(np.asarray(s) * 1e-3, axis=0), axis=1)))
            for s in strokes_mm
        )
        up_travel = sum(
            float(np.linalg.norm((np.asarray(b)[0] - np.asarray(a)[-1]) * 1e-3))
            for a, b in itertools.pairwise(strokes_mm)
        )
        return DrawReport(
            method=method,
            model=robot.model.name,
            backend=robot.name,
            success=self.success,
            strokes=len(strokes_mm),
            strokes_done=self.done,
            first_stroke=self.opt.first_stroke,
            points=int(sum(len(s) for s in strokes_mm)),
            pen_down_length_m=down_len,
            pen_up_travel_m=up_travel,
            plan_time_s=self.opt.plan_time_s,
            drawing_time_s=robot.time - self.t0,
            wall_time_s=time.perf_counter() - self.wall0,
            max_path_deviation_m=deviation,
            max_tracking_error_m=max((r.max_tracking_error_m for r in results), default=0.0),
            max_joint_speed_ratio=max((r.max_joint_speed_ratio for r in results), default=0.0),
            min_table_clearance_m=min(
                (r.min_table_clearance_m for r in results), default=float("nan")
            ),
            collisions=int(collisions["total"]) if collisions else None,
            collision_detail=collisions,
            message=self.message,
            stroke_windows=self.windows,
            moves=results,
            fault=self.fault,
            pen_down_time_s=self.timing["pen_down"],
            pen_up_time_s=self.timing["pen_up"],
            other_time_s=self.timing["other"],
            planned_time_s=self.timing["planned"],
            pieces=self.pieces,
            joint_accel_limit=float(np.min(self.a_joint)),
            model_qdd_max=float(np.min(robot.model.qdd_max)),
            max_joint_accel_ratio=_accel_ratio(results, self.a_joint, self.ctl.dt),
        )


#: The move names of pen pieces (strokes, hops, pen up/down, lifts) in a drawing's results.
_PEN_MOVES = ("stroke ", "hop to ", "pen up ", "pen down ", "lift pen")


def _accel_ratio(results: list[MoveResult], a_joint: Array, dt: float) -> float:
    """Largest commanded joint acceleration over one period during the pen pieces (second
    differences of the moves' logged commands, one per period), over ``a_joint``."""
    qs: list[Array] = []
    pen: list[bool] = []
    t_last = -np.inf
    for r in results:
        a = r.log.arrays()
        is_pen = r.name.startswith(_PEN_MOVES)
        for t, q in zip(a["t"], a["q_cmd"], strict=True):
            if t <= t_last + 1e-9:  # a move's first row repeats the one before's last
                qs[-1] = q
                continue
            t_last = t
            qs.append(q)
            pen.append(is_pen)
    if len(qs) < 3:
        return 0.0
    Q = np.asarray(qs)
    dd = np.abs(Q[2:] - 2.0 * Q[1:-1] + Q[:-2]) / (dt * dt * np.asarray(a_joint, float))
    sel = np.asarray(pen[1:-1])
    return float(np.max(dd[sel])) if np.any(sel) else 0.0


def _tcp_deviation(
    ctl: Controller,
    results: list[MoveResult],
    strokes_mm: list[Array],
    windows: list[tuple[int, float, float]],
    T_base_paper: Array,
) -> float:
    """Deviation from the measured TCP while drawing (kinematic backend: no contact model)."""
    ts: list[float] = []
    ps: list[Array] = []
    T_paper_base = se3.inverse(T_base_paper)
    for r in results:
        if not r.name.startswith("stroke "):
            continue
        a = r.log.arrays()
        for t, q in zip(a["t"], a["q_meas"], strict=True):
            p = ctl.tcp_pose(q)[:3, 3]
            ps.append(T_paper_base[:3, :3] @ p + T_paper_base[:3, 3])
            ts.append(t)
    if not ps:
        return 0.0
    P = np.asarray(ps)
    return float(trace_deviation_m(P[:, :2], np.asarray(ts), strokes_mm, windows) or 0.0)
