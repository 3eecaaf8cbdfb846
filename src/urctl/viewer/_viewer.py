"""The browser 3D viewer (viser): robot, table, frames, goal gizmo, live run display.

Threads: viser serves HTTP/websocket from its own thread; :class:`Viewer` adds one
display thread that pushes the latest robot state to the browser at ``display_hz``.
The live API (:meth:`Viewer.update`, :meth:`Viewer.show_waypoints`,
:meth:`Viewer.show_path`, :meth:`Viewer.add_trace_points`) only stores data and returns
at once; nothing it does waits on the network or on a browser being open.

Frames: ``world`` is the table (z up, table top at z = 0); the robot's ``base`` sits in it
at ``T_world_base`` (identity by default). Every pose argument names its frame.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import math
import socket
import sys
import threading
import time
import webbrowser
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl.errors import InvalidInputError, OptionalDependencyError, PortInUseError
from urctl.kinematics.fk import as_joints, fk
from urctl.kinematics.ik import ik
from urctl.kinematics.select import nearest_equivalent
from urctl.models import URModel
from urctl.se3 import matrix_from_quat, validate_pose
from urctl.viewer._scene import GHOST_COLOR, GHOST_OPACITY, SceneMixin
from urctl.viewer.geometry import RobotGeometry, robot_geometry

__all__ = [
    "DEFAULT_DISPLAY_HZ",
    "METHODS",
    "PortInUseError",
    "Viewer",
    "check_port_free",
    "nearest_solution",
]

Array = NDArray[np.float64]

#: Rate (Hz) at which the display thread pushes the robot's state to the browser.
DEFAULT_DISPLAY_HZ = 30.0
#: Control schemes offered by the "Move" button (see ``urctl.control``).
METHODS = ("ik", "rr", "tj", "dls")
_JOINT_NAMES = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
_SLIDER_PERIOD = 0.1  # s between slider refreshes while the robot moves


def check_port_free(host: str, port: int) -> None:
    """Raise :class:`PortInUseError` if ``host:port`` cannot be bound for listening."""
    if not (0 < int(port) < 65536):
        raise InvalidInputError(f"port must be 1..65535, got {port}")
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        # The server binds with SO_REUSEADDR too (asyncio's default on POSIX), so a port in
        # TIME_WAIT counts as free, and one with a listener counts as taken.
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, int(port)))
        except OSError:
            raise PortInUseError(host, int(port)) from None


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Swallow what viser prints to stdout (its banner) while the server starts or stops."""
    with contextlib.redirect_stdout(io.StringIO()):
        yield


def _import_viser():
    try:
        import viser
    except ImportError:
        raise OptionalDependencyError("the 3D viewer", "viewer", "viser") from None
    return viser


def nearest_solution(model: URModel, solutions: Array, q_ref: Array) -> Array | None:
    """The row of ``solutions`` ``(k, 6)`` nearest ``q_ref`` (rad, largest joint change), each
    joint moved to its 2 pi equivalent inside the model's limits nearest ``q_ref``
    (:func:`~urctl.kinematics.select.nearest_equivalent`); ``None`` if no row is usable."""
    sols = np.asarray(solutions, dtype=np.float64).reshape(-1, 6)
    cand = nearest_equivalent(sols, q_ref, model.q_min, model.q_max)
    ok = np.all(np.isfinite(cand), axis=-1)
    if not np.any(ok):
        return None
    d = np.where(ok, np.max(np.abs(np.nan_to_num(cand) - q_ref), axis=-1), np.inf)
    return cand[int(np.argmin(d))]


@dataclass(frozen=True)
class Look:
    """How a :class:`Viewer` shows itself.

    Attributes:
        open_browser: open the page in the default browser once the server is up.
        display_hz: display rate of live updates (Hz).
        prefer_meshes: draw the example-robot-data meshes when the model has them
            (otherwise capsules along the DH links).
        shadows, environment_map: rendering quality; turn both off for software-rendered
            (headless) browsers, where they cost seconds per first frame.
        goal_controls: show the goal gizmo and its "Goal" panel (off for replays).
        label: the page's title (default ``urctl``).
    """

    open_browser: bool = False
    display_hz: float = DEFAULT_DISPLAY_HZ
    prefer_meshes: bool = True
    shadows: bool = True
    environment_map: bool = True
    goal_controls: bool = True
    label: str | None = None


class Viewer(SceneMixin):
    """A viser server showing one UR arm, its frames and its plans; live and thread-safe.

    Args:
        model: the arm (:func:`urctl.model`).
        port: TCP port of the web page (HTTP and websocket on the same port).
        host: address to bind; ``127.0.0.1`` keeps the viewer local.
        on_move: ``on_move(method, T_base_goal)`` called (in a worker thread) by the "Move"
            button, with ``method`` one of :data:`METHODS` and ``T_base_goal`` the goal pose
            of the TCP in ``base`` (4x4, metres). Default: move the drawn robot to the IK
            solution nearest the current joint angles.
        T_tool0_tcp: the mounted tool's TCP in the flange frame (4x4, metres); identity
            draws the TCP frame on tool0.
        T_world_base: where the robot's base stands on the table (4x4, metres).
        q: the initial joint angles (rad), default the model's home (:attr:`URModel.home`).
        look: the browser, display rate, meshes, rendering quality and goal controls
            (:class:`Look`).

    Raises:
        PortInUseError: ``port`` is taken (checked before viser starts).
        OptionalDependencyError: viser is not installed (``pip install 'urctl[viewer]'``).
    """

    def __init__(
        self,
        model: URModel,
        port: int = 8080,
        host: str = "127.0.0.1",
        *,
        on_move: Callable[[str, Array], Any] | None = None,
        T_tool0_tcp: ArrayLike | None = None,
        T_world_base: ArrayLike | None = None,
        q: ArrayLike | None = None,
        look: Look | None = None,
    ) -> None:
        look = look or Look()
        display_hz, prefer_meshes, label = look.display_hz, look.prefer_meshes, look.label
        shadows, environment_map, goal_controls = (
            look.shadows,
            look.environment_map,
            look.goal_controls,
        )
        open_browser = look.open_browser
        viser = _import_viser()
        if not display_hz > 0:
            raise InvalidInputError(f"display_hz must be positive, got {display_hz}")
        check_port_free(host, port)
        self.model = model
        self.host = host
        self.port = int(port)
        self.on_move = on_move
        self.T_tool0_tcp = (
            np.eye(4) if T_tool0_tcp is None else validate_pose(T_tool0_tcp, "T_tool0_tcp").copy()
        )
        self.T_world_base = (
            np.eye(4)
            if T_world_base is None
            else validate_pose(T_world_base, "T_world_base").copy()
        )
        self.geometry: RobotGeometry = robot_geometry(model, prefer_meshes=prefer_meshes)
        self._period = 1.0 / display_hz
        self._shadows = bool(shadows)
        self._environment_map = bool(environment_map)
        self._goal_controls = bool(goal_controls)
        q0 = model.home.copy() if q is None else as_joints(q).astype(float).copy()

        # Latest state: a tuple swapped atomically by update(), read by the display thread.
        self._seq = itertools.count(2)
        self._latest: tuple[Array, float | None, int] = (q0, None, 1)
        self._shown_seq = 0
        self._q_shown = q0.copy()
        self._pending_lock = threading.Lock()
        self._pending: list[tuple[str, Any]] = []
        self._trace_chunks = 0
        self._trace_last: Array | None = None
        self._closed = threading.Event()
        self._moving = threading.Event()
        self._ghost_lock = threading.Lock()
        self._ghost_dirty = False
        self._frames_pushed = 0
        self._time_text_at = 0.0
        self._time_shown: float | None = None

        with _quiet_stdout():  # viser prints a banner; stdout may carry a --json report
            self.server = viser.ViserServer(
                host=host, port=self.port, label=label or "urctl", verbose=False
            )
        if self.server.get_port() != self.port:  # viser moved to another port: a race lost
            self._stop_server()
            raise PortInUseError(host, self.port)
        try:
            self._build_scene()
            self._build_gui()
            self._push_robot(q0, None)
        except Exception:
            self._stop_server()
            raise
        self._thread = threading.Thread(target=self._display_loop, name="urctl-viewer", daemon=True)
        self._thread.start()
        if open_browser:
            threading.Thread(target=webbrowser.open, args=(self.url,), daemon=True).start()

    # ------------------------------------------------------------------ properties

    @property
    def url(self) -> str:
        """The page's address, e.g. ``http://127.0.0.1:8080``."""
        host = "localhost" if self.host in ("0.0.0.0", "::") else self.host
        if ":" in host:
            host = f"[{host}]"  # an IPv6 literal
        return f"http://{host}:{self.port}"

    @property
    def q(self) -> Array:
        """The latest joint angles given to the viewer (rad), shape ``(6,)`` (a copy)."""
        return self._latest[0].copy()

    @property
    def frames_pushed(self) -> int:
        """How many robot states the display thread has sent to the browser so far."""
        return self._frames_pushed

    # ------------------------------------------------------------------ live API

    def update(self, q: ArrayLike, t: float | None = None) -> None:
        """Show the robot at joint angles ``q`` (rad, ``(6,)``) at robot time ``t`` (s).

        Thread-safe and non-blocking: stores the latest state only; the display thread
        sends it to the browser at the display rate, dropping intermediate states.
        """
        arr = np.array(q, dtype=np.float64).reshape(-1)
        if arr.shape != (6,) or not np.all(np.isfinite(arr)):
            raise InvalidInputError(f"q must be 6 finite joint angles (rad), got {np.shape(q)}")
        # next() on itertools.count is atomic under the GIL: concurrent writers (a run and
        # the GUI sliders) never reuse a sequence number, so the newest state always shows.
        self._latest = (arr, None if t is None else float(t), next(self._seq))

    def show_waypoints(self, T_base_waypoints: Sequence[ArrayLike] | ArrayLike) -> None:
        """Draw waypoint frames (poses in ``base``, each 4x4, metres); replaces earlier ones."""
        T = np.asarray(T_base_waypoints, dtype=np.float64).reshape(-1, 4, 4)
        self._queue("waypoints", T.copy())

    def show_path(self, points_base: ArrayLike) -> None:
        """Draw the planned TCP path: points ``(n, 3)`` in ``base`` (metres), as a polyline."""
        P = np.asarray(points_base, dtype=np.float64).reshape(-1, 3)
        self._queue("path", P.copy())

    def show_obstacles(self, scene: Any) -> None:
        """Draw a :class:`~urctl.collision.Scene`'s obstacles (base frame) as translucent solids."""
        self._queue("obstacles", tuple(getattr(scene, "obstacles", ()) or ()))

    def show_joint_path(self, q_path: ArrayLike, step_rad: float = 0.02) -> None:
        """Draw the TCP's trace along a planned joint path (waypoints joined by straight
        joint segments, rad), sampled every ``step_rad``."""
        from urctl.kinematics.fk import fk

        Q = np.asarray(q_path, dtype=float).reshape(-1, 6)
        pts = [Q[:1]]
        for a, b in itertools.pairwise(Q):
            n = max(1, int(np.ceil(float(np.max(np.abs(b - a))) / step_rad)))
            pts.append(a + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a))
        T = fk(self.model, np.vstack(pts)) @ self.T_tool0_tcp
        self.show_path(T[:, :3, 3])

    def add_trace_points(self, points_base: ArrayLike, *, new_stroke: bool = False) -> None:
        """Append pen-trace points ``(n, 3)`` in ``base`` (metres), drawn as lines joining them.

        ``new_stroke=True`` starts a new polyline (the pen was lifted before these points).
        """
        P = np.asarray(points_base, dtype=np.float64).reshape(-1, 3)
        self._queue("trace", (P.copy(), bool(new_stroke)))

    def clear_trace(self) -> None:
        """Remove the pen trace drawn so far."""
        self._queue("clear_trace", None)

    def set_status(self, text: str) -> None:
        """Show a one-line status message in the GUI panel."""
        self._queue("status", str(text))

    def set_goal(self, T_base_goal: ArrayLike) -> None:
        """Put the goal gizmo at ``T_base_goal`` (TCP goal pose in ``base``, 4x4, metres)."""
        T = np.asarray(T_base_goal, dtype=np.float64).reshape(4, 4)
        self._set_pose(self._goal, self._world(T))
        if self._ghost_box.value:
            self._refresh_ghosts()

    @property
    def goal(self) -> Array:
        """The goal gizmo's pose: TCP goal in ``base`` (4x4, metres)."""
        return self._T_base_goal()

    def request_move(self, method: str | None = None) -> threading.Thread | None:
        """Do what the "Move" button does: run ``on_move(method, goal)`` in a worker thread.

        ``method`` defaults to the scheme chosen in the dropdown. Returns the worker thread,
        or ``None`` if a move is already running.
        """
        if method is not None:
            if method not in METHODS:
                raise InvalidInputError(
                    f"unknown scheme {method!r}; choose one of {', '.join(METHODS)}"
                )
            self._method.value = method
        return self._on_move_click(None)

    def show_ik_solutions(self, show: bool = True) -> None:
        """Show (or hide) the goal's IK solutions as translucent ghost robots."""
        self._ghost_box.value = bool(show)
        self._refresh_ghosts()

    @property
    def ghosts_visible(self) -> int:
        """How many ghost robots are shown."""
        return sum(1 for hs in self._ghost_handles if hs and hs[0].visible)

    def set_robot_visible(self, visible: bool) -> None:
        """Show or hide the robot's meshes (frames and plans stay)."""
        with self.server.atomic():
            for h in self._link_handles:
                h.visible = bool(visible)

    def close(self) -> None:
        """Stop the display thread and the server; safe to call twice."""
        if self._closed.is_set():
            return
        self._closed.set()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
        self._stop_server()

    def _stop_server(self) -> None:
        with _quiet_stdout():  # viser prints "Server stopped"
            self.server.stop()

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def wait_closed(self) -> None:
        """Block until :meth:`close` is called (use it to serve until Ctrl-C)."""
        while not self._closed.wait(0.5):
            pass

    # ------------------------------------------------------------------ internals

    def _queue(self, kind: str, data: Any) -> None:
        with self._pending_lock:
            if kind in ("waypoints", "path", "status"):  # latest wins
                self._pending = [(k, d) for k, d in self._pending if k != kind]
            self._pending.append((kind, data))

    def _build_gui(self) -> None:
        gui = self.server.gui
        self._status = gui.add_markdown(f"**urctl** · {self.model.name} · {self.geometry.source}")
        self._time_text = gui.add_markdown("t = –")
        with gui.add_folder("Joints (deg)"):
            self._sliders = []
            for i, name in enumerate(_JOINT_NAMES):
                lo = max(math.degrees(self.model.q_min[i]), -360.0)
                hi = min(math.degrees(self.model.q_max[i]), 360.0)
                s = gui.add_slider(name, min=lo, max=hi, step=0.5, initial_value=0.0)
                s.on_update(self._on_slider)
                self._sliders.append(s)
        with gui.add_folder("Goal", visible=self._goal_controls) as self._goal_folder:
            self._method = gui.add_dropdown("scheme", METHODS, initial_value="ik")
            self._move_button = gui.add_button("Move")
            self._move_button.on_click(self._on_move_click)
            self._goal_to_tcp = gui.add_button("Goal to TCP")
            self._goal_to_tcp.on_click(lambda _e: self._reset_goal())
            self._ghost_box = gui.add_checkbox("show IK solutions", initial_value=False)
            self._ghost_box.on_update(lambda _e: self._refresh_ghosts())
            self._goal_text = gui.add_markdown("")
        self._goal.on_update(self._on_goal_update)

    # GUI callbacks (run in viser's worker threads)

    def _on_slider(self, event: Any) -> None:
        if event.client is None:  # set by the display thread to follow live q
            return
        q = np.radians([s.value for s in self._sliders])
        self.update(q, self._latest[1])

    def _T_base_goal(self) -> Array:
        T_world_goal = np.eye(4)
        T_world_goal[:3, :3] = matrix_from_quat(self._goal.wxyz)
        T_world_goal[:3, 3] = self._goal.position
        return np.linalg.inv(self.T_world_base) @ T_world_goal

    def _reset_goal(self) -> None:
        self._set_pose(self._goal, self._world(fk(self.model, self._latest[0]) @ self.T_tool0_tcp))
        self._refresh_ghosts()

    def _on_goal_update(self, _event: Any) -> None:
        if not self._ghost_box.value:
            return
        # Drags fire many events: one refresh at a time, and one more after the last event.
        self._ghost_dirty = True
        if not self._ghost_lock.acquire(blocking=False):
            return
        try:
            while self._ghost_dirty:
                self._ghost_dirty = False
                self._refresh_ghosts()
        finally:
            self._ghost_lock.release()
        if self._ghost_dirty:  # an event arrived between the last check and the release
            self._on_goal_update(_event)

    def goal_solutions(self) -> Array:
        """IK solutions ``(k, 6)`` (rad; NaN rows for missing branches) for the goal gizmo."""
        T_base_tool0 = self._T_base_goal() @ np.linalg.inv(self.T_tool0_tcp)
        return np.asarray(ik(self.model, T_base_tool0, self._latest[0]), dtype=np.float64).reshape(
            -1, 6
        )

    def _refresh_ghosts(self) -> None:
        show = bool(self._ghost_box.value)
        sols = self.goal_solutions() if show else np.empty((0, 6))
        valid = [s for s in sols if np.all(np.isfinite(s))]
        while show and len(self._ghost_handles) < len(valid):
            k = len(self._ghost_handles)
            self._ghost_handles.append(
                [
                    self.server.scene.add_mesh_simple(
                        f"/ghosts/{k}/{link.name}",
                        link.vertices,
                        link.faces,
                        color=GHOST_COLOR,
                        opacity=GHOST_OPACITY,
                        cast_shadow=False,
                        receive_shadow=False,
                    )
                    for link in self.geometry.links
                ]
            )
        with self.server.atomic():
            for k, handles in enumerate(self._ghost_handles):
                visible = show and k < len(valid)
                if visible:
                    poses = self.T_world_base @ self.geometry.link_poses(valid[k])
                    for h, T in zip(handles, poses, strict=True):
                        self._set_pose(h, T)
                for h in handles:
                    h.visible = visible
        if show:
            self._goal_text.content = (
                f"{len(valid)} IK solution(s) for the goal" if valid else "goal out of reach"
            )
        else:
            self._goal_text.content = ""

    def _on_move_click(self, _event: Any) -> threading.Thread | None:
        if self._moving.is_set():
            return None
        method = str(self._method.value)
        T_base_goal = self._T_base_goal()
        self._moving.set()
        self._move_button.disabled = True

        def run() -> None:
            try:
                if self.on_move is not None:
                    self.on_move(method, T_base_goal)
                else:
                    self._default_move(T_base_goal)
            except Exception as exc:  # shown to the user, the server keeps running
                self._queue("status", f"move failed: {exc}")
            finally:
                self._moving.clear()
                self._move_button.disabled = False

        worker = threading.Thread(target=run, name="urctl-viewer-move", daemon=True)
        worker.start()
        return worker

    def _default_move(self, T_base_goal: Array) -> None:
        """Move the drawn robot (no backend) to the IK solution nearest the current pose."""
        q_from = self._latest[0].copy()
        T_base_tool0 = T_base_goal @ np.linalg.inv(self.T_tool0_tcp)
        q_to = nearest_solution(
            self.model, np.asarray(ik(self.model, T_base_tool0, q_from)).reshape(-1, 6), q_from
        )
        if q_to is None:
            self._queue("status", "goal out of reach: no IK solution")
            return
        span = float(np.max(np.abs(q_to - q_from) / self.model.qd_max))
        duration = min(max(2.0 * span, 0.3), 4.0)
        t0 = time.monotonic()
        while not self._closed.is_set():
            s = min((time.monotonic() - t0) / duration, 1.0)
            s = s * s * (3 - 2 * s)
            self.update(q_from + s * (q_to - q_from))
            if s >= 1.0:
                break
            time.sleep(self._period)
        self._queue("status", f"moved to {np.round(np.degrees(q_to), 1).tolist()} deg")

    # display thread

    def _display_loop(self) -> None:
        next_t = time.monotonic()
        slider_seq, slider_time = 0, 0.0
        reported: set[str] = set()
        while not self._closed.is_set():
            try:
                self._flush_pending()
                q, t, seq = self._latest
                if seq != self._shown_seq:
                    self._shown_seq = seq
                    self._push_robot(q, t)
                    self._frames_pushed += 1
                now = time.monotonic()
                if (
                    t is not None
                    and t != self._time_shown
                    and now - self._time_text_at >= _SLIDER_PERIOD
                ):
                    self._time_text.content = f"t = {t:.3f} s"  # robot time, at ~10 Hz
                    self._time_shown, self._time_text_at = t, now
                if seq != slider_seq and now - slider_time >= _SLIDER_PERIOD:
                    self._sync_sliders(q)  # the sliders follow the robot at ~10 Hz
                    slider_seq, slider_time = seq, now
            except Exception as exc:  # never die silently: the run keeps going without display
                if self._closed.is_set():
                    break
                if repr(exc) not in reported:  # once per distinct error, not at 30 Hz
                    reported.add(repr(exc))
                    print(f"urctl viewer: display error: {exc!r}", file=sys.stderr)
            next_t += self._period
            delay = next_t - time.monotonic()
            if delay < 0:
                next_t = time.monotonic()
                delay = 0.0
            self._closed.wait(delay)

    def _sync_sliders(self, q: Array) -> None:
        deg = np.degrees(q)
        for s, v in zip(self._sliders, deg, strict=True):
            v = float(np.clip(round(v * 2) / 2, s.min, s.max))
            if s.value != v:
                s.value = v
