"""One drawing run from a saved plan: the plan state (``plan.json``), the run, its report.

A drawing is planned once (:func:`urctl.tasks.draw.plan_drawing`) and its state written to
the run folder's ``plan.json`` (:class:`PlanState`), so ``urctl draw --resume DIR`` can go
on from the first stroke the log does not mark done (:func:`first_undone_stroke`).
:class:`DrawSession` draws the strokes of a state on a backend and assembles the report;
the caller owns the backend, the log file, the viewer and the video (the run layer's
:class:`~urctl.runs.session.RunSession` opens and closes them, :func:`urctl.runs.draw.draw_plan`
drives the session) and hands in what the session needs as plain callables.

Units: strokes in mm in the paper frame; ``T_base_paper`` a 4x4 pose in metres; times in
seconds of robot time.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from urctl.backends.base import PEN, Robot, SupportsPaper
from urctl.collision import DEFAULT_MARGINS, Margins, Scene
from urctl.control.loop import Observer
from urctl.control.params import ControlParams
from urctl.errors import InvalidInputError, UrctlError
from urctl.tasks.draw.run import DrawReport, DrawRunOptions, check_drawing, run_drawing
from urctl.tasks.draw.settings import DrawSettings
from urctl.tasks.scenefile import margins_mm

__all__ = [
    "DrawSession",
    "PlanState",
    "check_fit",
    "clearance_fields",
    "default_corner",
    "first_undone_stroke",
    "split_trace",
    "tcp_trace_mm",
]

Array = NDArray[np.float64]

#: Where the default sheet's centre lies in base (m): 0.5 m in front of the robot, on the
#: table, well inside every UR model's reach with the pen pointing down.
DEFAULT_SHEET_CENTRE_M = (-0.5, 0.0)
#: A recorded pen trace jumping more than this between contact samples (mm) is a bounce:
#: the drawn picture is cut there instead of joined by a line the pen never drew.
TRACE_GAP_MM = 1.5
#: Pixels per mm of the drawn-picture renders (``drawn.png``, ``compare.png``).
RENDER_PX_PER_MM = 4.0
#: Without a contact model (kinematic, real robot) the pen counts as on the paper while the
#: TCP (the free pen tip) is at most this high above the sheet (m); strokes are commanded
#: 2 mm below it, pen-up moves 10 mm above, so 0.1 mm only adds the last instant of a lift.
PEN_CONTACT_HEIGHT_M = 1e-4
#: Consecutive trace points closer than this (mm) are thinned out of a logged trace.
TRACE_STEP_MM = 0.05


def default_corner(paper_mm: tuple[float, float]) -> Array:
    """TCP pose vector (m, rad) at the corner of a sheet centred at
    :data:`DEFAULT_SHEET_CENTRE_M` in base, pen pointing down (rotated pi about x)."""
    w, h = paper_mm
    cx, cy = DEFAULT_SHEET_CENTRE_M
    return np.array([cx - w / 2000.0, cy - h / 2000.0, 0.0, np.pi, 0.0, 0.0])


@dataclass(frozen=True)
class DrawHow:
    """How a plan is to be drawn (what :meth:`PlanState.from_plan` keeps beside it): the
    control scheme ``method``, the robot ``model``'s name, the ``backend`` named (None:
    the default), the pen's speed (m/s), its lift height (m) and the fraction of the joint
    speed limits."""

    method: str
    model: str
    backend: str | None
    pen_speed: float
    lift: float
    speed: float


@dataclass
class PlanState:
    """What a drawing's ``plan.json`` holds: the plan, the paper frame and the settings.

    Attributes:
        strokes: the strokes in drawing order, each ``(n, 2)`` mm in the paper frame.
        paper_mm: the sheet's width and height (mm).
        T_base_paper: the paper frame in base (4x4, m).
        method: the control scheme (``ik``, ``rr``, ``dls``).
        model: the robot model's name.
        pen_speed: drawing speed (m/s); lift: pen-up height (m); speed: fraction of the
            joint speed limits.
        plan: the planner's summary (:meth:`DrawingPlan.summary`).
        image: the input image's path; backend: the backend named when planning (None:
            the default); obstacles: the scene's obstacles (``Scene.to_dicts``) or None;
            margins: the safety margins (mm, :func:`~urctl.tasks.scenefile.margins_mm`),
            None for the defaults.
    """

    strokes: list[Array]
    paper_mm: tuple[float, float]
    T_base_paper: Array
    method: str
    model: str
    pen_speed: float
    lift: float
    speed: float
    plan: dict[str, Any]
    image: str = ""
    backend: str | None = None
    obstacles: list[dict[str, Any]] | None = None
    margins: dict[str, float] | None = None

    @classmethod
    def from_plan(
        cls,
        plan: Any,
        T_base_paper: Array,
        image: str,
        how: DrawHow,
        scene: Scene | None = None,
        margins: Margins | None = None,
    ) -> PlanState:
        """The state of a fresh :class:`~urctl.tasks.draw.DrawingPlan`, drawn as ``how``
        says, around ``scene``'s obstacles with ``margins``."""
        return cls(
            strokes=[np.asarray(s, float) for s in plan.strokes],
            paper_mm=(float(plan.paper_mm[0]), float(plan.paper_mm[1])),
            T_base_paper=np.asarray(T_base_paper, float),
            method=how.method,
            model=how.model,
            pen_speed=how.pen_speed,
            lift=how.lift,
            speed=how.speed,
            plan=plan.summary(),
            image=image,
            backend=how.backend,
            # kept in plan.json so that --resume plans around the same obstacles
            obstacles=scene.to_dicts() if scene is not None else None,
            # and keeps the same margins
            margins=None if margins is None else margins_mm(margins),
        )

    def to_dict(self) -> dict[str, Any]:
        """The ``plan.json`` document (``obstacles`` only when there are some)."""
        doc: dict[str, Any] = {
            "image": self.image,
            "paper_mm": list(self.paper_mm),
            "T_base_paper": np.asarray(self.T_base_paper).tolist(),
            "method": self.method,
            "model": self.model,
            "backend": self.backend,
            "pen_speed": self.pen_speed,
            "lift": self.lift,
            "speed": self.speed,
            "strokes": [np.asarray(s).tolist() for s in self.strokes],
            "plan": self.plan,
        }
        if self.obstacles is not None:
            doc["obstacles"] = self.obstacles
        if self.margins is not None:
            doc["margins"] = self.margins
        return doc

    @classmethod
    def from_dict(cls, doc: Any, where: str) -> PlanState:
        """The state a ``plan.json`` document describes; ``where`` names it in errors."""
        required = [f.name for f in dataclasses.fields(cls) if f.default is dataclasses.MISSING]
        missing = [k for k in required if not isinstance(doc, dict) or k not in doc]
        if missing:
            raise InvalidInputError(
                f"{where}: plan.json lacks {', '.join(missing)}; it is not a plan urctl wrote"
            )
        try:
            return cls(
                strokes=[np.asarray(s, float) for s in doc["strokes"]],
                paper_mm=(float(doc["paper_mm"][0]), float(doc["paper_mm"][1])),
                T_base_paper=np.asarray(doc["T_base_paper"], float),
                method=str(doc["method"]),
                model=str(doc["model"]),
                pen_speed=float(doc["pen_speed"]),
                lift=float(doc["lift"]),
                speed=float(doc["speed"]),
                plan=dict(doc["plan"]),
                image=str(doc.get("image", "")),
                backend=doc.get("backend"),
                obstacles=doc.get("obstacles") or None,
                margins=doc.get("margins") or None,
            )
        except (TypeError, ValueError, IndexError) as exc:
            raise InvalidInputError(
                f"{where}: plan.json has a malformed field ({exc}); it is not a plan urctl wrote"
            ) from None

    @classmethod
    def load(cls, run_dir: str | Path, where: str) -> PlanState:
        """Read ``run_dir/plan.json``; ``where`` (e.g. ``--resume DIR``) names it in errors."""
        path = Path(run_dir) / "plan.json"
        if not path.is_file():
            raise InvalidInputError(f"{where}: no plan.json there; is it a drawing's run folder?")
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise InvalidInputError(f"{where}: plan.json is unreadable ({exc})") from None
        return cls.from_dict(doc, where)

    def scene(self) -> Scene | None:
        """The obstacles the drawing plans around (None without any)."""
        return Scene.from_dicts(self.obstacles) if self.obstacles else None

    def safety_margins(self) -> Margins:
        """The safety margins the drawing keeps (the defaults when none were given)."""
        if self.margins is None:
            return DEFAULT_MARGINS
        m = self.margins
        try:
            return Margins(
                float(m["table_mm"]) / 1e3,
                float(m["obstacle_mm"]) / 1e3,
                float(m["self_mm"]) / 1e3,
                float(m["touch_mm"]) / 1e3,
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise InvalidInputError(
                f"plan.json has malformed margins ({exc}); it is not a plan urctl wrote"
            ) from None

    def settings(self) -> DrawSettings:
        """The execution settings; raises InvalidInputError for a pen speed or lift out of range."""
        return DrawSettings(pen_speed=self.pen_speed, lift_m=self.lift)

    def params(self) -> ControlParams:
        """The control parameters (the speed fraction of the joint limits)."""
        return ControlParams(speed_fraction=self.speed)


def tcp_trace_mm(
    model: Any, q: Array, T_base_paper: Array, T_tool0_tcp: Array = PEN.T_tool0_tcp
) -> list[list[float]]:
    """The pen trace (``[[x, y], ...]`` mm in the paper frame) of joint samples ``q``
    (``(n, 6)``): FK of each to the TCP, kept where the tip is on the paper (at most
    :data:`PEN_CONTACT_HEIGHT_M` above it), thinned to :data:`TRACE_STEP_MM` steps. What a
    backend without a contact model (kinematic, real robot) drew, from its logged joints."""
    from urctl.kinematics import fk

    Q = np.asarray(q, float).reshape(-1, 6)
    if len(Q) == 0:
        return []
    p = fk(model, Q, frame="tcp", T_tool0_tcp=T_tool0_tcp)[:, :3, 3]
    R, o = T_base_paper[:3, :3], T_base_paper[:3, 3]
    local = (p - o) @ R  # base -> paper frame
    pts = local[local[:, 2] <= PEN_CONTACT_HEIGHT_M][:, :2] * 1000.0
    if len(pts) == 0:
        return []
    keep = [0]
    for i in range(1, len(pts)):
        if np.linalg.norm(pts[i] - pts[keep[-1]]) >= TRACE_STEP_MM:
            keep.append(i)
    if keep[-1] != len(pts) - 1:
        keep.append(len(pts) - 1)
    return np.round(pts[keep], 3).tolist()


def check_fit(state: PlanState, first_stroke: int = 0) -> None:
    """The checks a run makes before it moves, without a backend: the pen speed, lift and
    speed fraction in range and every stroke reachable with the pen (at the paper and at the
    lift height) clear of the scene, as :func:`~urctl.tasks.draw.run.run_drawing` checks
    them. Raises the run's error (e.g. "the drawing does not fit the workspace")."""
    from urctl.backends import make_backend
    from urctl.control.loop import Controller, ControllerConfig
    from urctl.models import model as get_model

    settings, params = state.settings(), state.params()
    m = get_model(state.model)
    robot = make_backend("kinematic", m, q0=m.home, tool=settings.tool)
    try:
        ctl = Controller(
            robot,
            state.method,
            params,
            config=ControllerConfig(
                tool=settings.tool,
                tcp_margin_m=-(settings.press_m + 0.002),
                scene=state.scene(),
                margins=state.safety_margins(),
            ),
        )
        check_drawing(ctl, state.strokes[first_stroke:], state.T_base_paper, settings.lift_m)
    finally:
        robot.close()


#: Moves of a drawing during which the pen tip touches (or is about to touch) the paper: a
#: blended hop leaves one stroke's end and lands pressed on the next stroke's start.
_PEN_MOVES = ("pen down", "stroke ", "pen up", "lift pen", "hop to stroke")
#: What a drawing report says about the pen tip's height below the paper.
PEN_CONTACT_NOTE = (
    "the sprung pen's tip is commanded press_m into the paper while drawing: its contact "
    "with the paper is expected and not a collision; min_table_clearance_m is with the pen up"
)


def clearance_fields(rep: DrawReport, press_m: float) -> dict[str, Any]:
    """The report's clearance fields, the pen apart: ``min_table_clearance_m`` over the moves
    with the pen up (approach and travel; None if there were none) and ``pen`` with the
    lowest tip height while drawing (negative: pressed into the paper, as intended)."""
    up = [r.min_table_clearance_m for r in rep.moves if not r.name.startswith(_PEN_MOVES)]
    down = [r.min_table_clearance_m for r in rep.moves if r.name.startswith(_PEN_MOVES)]
    finite = [v for v in up if np.isfinite(v)]
    return {
        "min_table_clearance_m": min(finite) if finite else None,
        "pen": {
            "min_tip_height_m": min(down) if down else None,
            "press_m": press_m,
            "note": PEN_CONTACT_NOTE,
        },
    }


def first_undone_stroke(log_records: Iterable[dict[str, Any]]) -> int:
    """The first stroke index no ``stroke_done`` event of a run log marks as drawn."""
    done = {int(r["stroke"]) for r in log_records if r.get("event") == "stroke_done"}
    first = 0
    while first in done:
        first += 1
    return first


def split_trace(traces: list[Array], gap_mm: float = TRACE_GAP_MM) -> list[Array]:
    """Cut each stroke's trace (``(n, 2)`` mm) where consecutive contact points jump more
    than ``gap_mm`` (the pen bounced); pieces of fewer than two points are dropped."""
    out: list[Array] = []
    for t in traces:
        if len(t) < 2:
            continue
        jumps = np.where(np.linalg.norm(np.diff(t, axis=0), axis=1) > gap_mm)[0]
        for seg in np.split(t, jumps + 1):
            if len(seg) >= 2:
                out.append(seg)
    return out


#: ``log(kind, t=..., **fields)``: how the session writes events to the run log.
EventLog = Callable[..., None]


@dataclass
class DrawSession:
    """Draw a :class:`PlanState` on ``robot`` from ``first_stroke`` on.

    Call :meth:`prepare` once (the sheet goes into a simulated backend), :meth:`draw` for
    the run and :meth:`report` for the report; :meth:`run_on` is the same drawing on
    another backend (the simulator preview of a real run).
    """

    robot: Robot
    state: PlanState
    first_stroke: int = 0
    scene: Scene | None = None
    #: The execution settings (default: the state's, :meth:`PlanState.settings`).
    settings: DrawSettings | None = None
    #: The control parameters (default: the state's, :meth:`PlanState.params`).
    params: ControlParams | None = None
    #: Recorded pen traces (mm) of the strokes drawn in this run, by stroke index.
    traces: dict[int, list[list[float]]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.scene is None:
            self.scene = self.state.scene()
        if self.settings is None:
            self.settings = self.state.settings()
        if self.params is None:
            self.params = self.state.params()

    def add_paper(self, robot: Any) -> None:
        """Put the sheet into a backend that models it (the simulation)."""
        if isinstance(robot, SupportsPaper):
            w, h = self.state.paper_mm
            robot.add_paper(self.state.T_base_paper, w / 1000.0, h / 1000.0)

    def prepare(self) -> None:
        """Get the run's backend ready: the sheet in a simulation."""
        self.add_paper(self.robot)

    def strokes_base(self, lift_m: float = 0.0) -> list[Array]:
        """Each stroke as planned, in base (m, ``(n, 3)``), ``lift_m`` above the paper."""
        T = self.state.T_base_paper
        return [
            np.c_[s[:, :2] * 1e-3, np.full(len(s), lift_m)] @ T[:3, :3].T + T[:3, 3]
            for s in self.state.strokes
        ]

    def path_points_base(self) -> Array:
        """Every stroke point in base (m), ``(n, 3)``: the planned path a viewer shows."""
        T = self.state.T_base_paper
        pts = [
            np.c_[s[:, :2] * 1e-3, np.zeros(len(s))] @ T[:3, :3].T + T[:3, 3]
            for s in self.state.strokes
        ]
        return np.concatenate(pts)

    def run_on(
        self,
        robot: Robot,
        *,
        observer: Observer | None = None,
        on_stroke: Callable[[int, int], None] | None = None,
        on_event: Callable[[str, dict[str, Any]], None] | None = None,
    ) -> DrawReport:
        """Draw the strokes on ``robot`` (this session's or a preview's)."""
        s = self.state
        return run_drawing(
            robot,
            s.strokes,
            s.T_base_paper,
            s.method,
            self.settings,
            self.params,
            DrawRunOptions(
                first_stroke=self.first_stroke,
                observer=observer,
                on_stroke=on_stroke,
                on_event=on_event,
                plan_time_s=float(s.plan["plan_time_s"]),
                scene=self.scene,
                margins=s.safety_margins(),
            ),
        )

    def start_event(self) -> dict[str, Any]:
        """The fields of the run log's ``start`` event."""
        return {
            "t": self.robot.time,
            "task": "draw",
            "method": self.state.method,
            "first_stroke": self.first_stroke,
            "strokes": len(self.state.strokes),
            "model": self.robot.model.name,
            "tool": "pen",
            "T_tool0_tcp": PEN.T_tool0_tcp,
        }

    def draw(
        self,
        log: EventLog,
        *,
        observer: Observer | None = None,
        on_stroke: Callable[[int, int], None] | None = None,
        viewer: Any = None,
    ) -> DrawReport:
        """Draw on the session's robot. Events go to ``log``; a ``stroke_done`` event
        carries the stroke's pen trace (``trace_mm``): the simulation's recorded contact,
        or on a backend without a contact model the TCP path from FK of the measured joints
        while the tip was on the paper (:func:`tcp_trace_mm`). It is also drawn in
        ``viewer`` (anything with ``add_trace_points``) when given."""
        robot = self.robot
        T = self.state.T_base_paper
        pen_down_at: dict[int, float] = {}
        has_paper = isinstance(robot, SupportsPaper)
        # joints measured from the pen going down to it coming up (backends without paper)
        down: list[Array] = []
        recording = [False]

        def record(t: float, q: Any, q_cmd: Any, pe: float, re: float) -> None:
            if recording[0]:
                down.append(np.array(q, float))

        def on_event(kind: str, data: dict[str, Any]) -> None:
            if kind == "stroke_done":
                k = data["stroke"]
                if has_paper:
                    tr = robot.pen_trace()  # type: ignore[attr-defined]
                    sel = tr.time_s >= pen_down_at.get(k, -1.0)
                    pts = np.round(tr.points[sel][:, :2] * 1000.0, 3).tolist()
                else:
                    pts = tcp_trace_mm(robot.model, np.asarray(down), T)
                    down.clear()
                self.traces[k] = pts
                log(kind, t=data["t"], stroke=k, trace_mm=pts)
                if viewer is not None and pts:
                    P = np.c_[np.asarray(pts) * 1e-3, np.zeros(len(pts))]
                    viewer.add_trace_points(P @ T[:3, :3].T + T[:3, 3], new_stroke=True)
                return
            if kind == "pen_down":
                pen_down_at[data["stroke"]] = data["t"]
                if not has_paper:
                    down.clear()
                    down.append(robot.q())
                    recording[0] = True
            elif kind == "pen_up":
                recording[0] = False
            log(kind, **data)

        def observe(t: float, q: Any, q_cmd: Any, pe: float, re: float) -> None:
            record(t, q, q_cmd, pe, re)
            if observer is not None:
                observer(t, q, q_cmd, pe, re)

        return self.run_on(robot, observer=observe, on_stroke=on_stroke, on_event=on_event)

    def report(
        self,
        rep: DrawReport,
        out: Path,
        *,
        previous_traces: Iterable[tuple[int, list[list[float]]]] = (),
        edges_img: Any = None,
        sim_tracking: dict[str, Any] | None = None,
    ) -> dict[str, Any]:
        """The run's report: the drawing report, the plan's numbers, and the drawn picture
        rendered from the recorded traces (earlier runs' ``previous_traces`` first, as read
        from the log) into ``out/drawn.png`` (and ``out/compare.png`` beside ``edges_img``: a
        raster, or the plan's ``(label, raster)`` panels, :meth:`DrawingPlan.compare_panels`).
        ``sim_tracking`` is the simulation's joint-tracking summary, if any."""
        plan = self.state.plan
        report = rep.to_dict()
        report.update(clearance_fields(rep, self.settings.press_m if self.settings else 0.0))
        report["sim_tracking"] = sim_tracking
        report["plan"] = plan
        report["margins"] = margins_mm(self.state.safety_margins())
        report["out"] = str(out)
        report["pen_up_travel_m"] = plan["pen_up_travel_m"]
        report["pen_down_length_m"] = plan["pen_down_length_m"]
        all_traces = dict(previous_traces)
        all_traces.update(self.traces)
        try:
            from urctl.tasks.draw import render_strokes_png, side_by_side
            from urctl.tasks.draw.render import panels

            if all_traces:
                pts = [np.asarray(all_traces[k]) for k in sorted(all_traces) if len(all_traces[k])]
                drawn = render_strokes_png(
                    split_trace(pts), self.state.paper_mm, out / "drawn.png", RENDER_PX_PER_MM
                )
                report["drawn_png"] = str(out / "drawn.png")
                report["trace_strokes"] = sorted(all_traces)
                if isinstance(edges_img, list):  # (label, raster) panels: image, plan
                    labels = [lab for lab, _ in edges_img] + ["drawn"]
                    panels([img for _, img in edges_img] + [drawn], labels, out / "compare.png")
                    report["compare_png"] = str(out / "compare.png")
                elif edges_img is not None:
                    trace = plan.get("trace")
                    label = {"edges": "input edges", "centerline": "input centre lines"}.get(
                        str(trace), "input paths" if "trace" in plan else "input"
                    )
                    side_by_side(edges_img, drawn, out / "compare.png", labels=(label, "drawn"))
                    report["compare_png"] = str(out / "compare.png")
            else:
                report["drawn_png"] = None
        except UrctlError as exc:
            report["render_skipped"] = str(exc)
        return report
