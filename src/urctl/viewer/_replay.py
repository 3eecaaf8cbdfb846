"""Replay a finished run's ``log.jsonl`` in the viewer, with a time slider and play/pause.

The log's schema and its reader (:func:`read_run_log`) live in :mod:`urctl.reports.runlog`;
this module draws what it reads.
"""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from urctl.kinematics.fk import fk
from urctl.models import URModel
from urctl.models import model as get_model
from urctl.reports.runlog import RunLog, read_run_log

__all__ = ["Replayer", "RunLog", "frame_replay", "read_run_log", "replay"]

Array = NDArray[np.float64]

#: Playback speeds offered in the GUI (multiples of real time).
SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x")
#: Most TCP path points drawn for a replayed run (the log is subsampled to this).
_MAX_PATH_POINTS = 4000


#: Events not marked in the scene (bookkeeping, not something the tool did).
_UNMARKED_EVENTS = frozenset({"log_start", "start", "end"})


def _event_time(ev: dict[str, Any], default: float) -> float:
    t = ev.get("t")
    return float(t) if isinstance(t, (int, float)) and math.isfinite(t) else default


class Replayer:
    """Time slider, play/pause and speed controls that drive a :class:`Viewer` from a log."""

    def __init__(self, viewer: Any, log: RunLog, camera: str | None = None) -> None:
        self.viewer = viewer
        self.log = log
        #: the replay's camera (``camera`` given: fitted to the whole run, else None)
        self.camera_pose = None
        self._playing = threading.Event()
        self._t = float(log.t[0])
        gui = viewer.server.gui
        t0, t1 = float(log.t[0]), float(log.t[-1])
        dt = float(np.median(np.diff(log.t))) if len(log.t) > 1 else 0.01
        step = max(min(dt, 0.01), 1e-3)
        with gui.add_folder("Replay", order=-1):
            self.slider = gui.add_slider(
                "time (s)", min=t0, max=max(t1, t0 + step), step=step, initial_value=t0
            )
            self.play_button = gui.add_button("Play")
            self.speed = gui.add_dropdown("speed", SPEEDS, initial_value="1x")
            self.loop = gui.add_checkbox("loop", initial_value=False)
            lines = [f"{len(log.t)} samples, {t1 - t0:.2f} s"]
            if log.skipped_lines:
                lines.append(f"({log.skipped_lines} truncated line skipped)")
            listed = [
                ev
                for ev in log.events
                if isinstance(ev.get("t"), (int, float)) and ev.get("event") != "log_start"
            ]
            for ev in listed[:30]:
                name = f" {ev['name']}" if isinstance(ev.get("name"), str) else ""
                lines.append(f"- {_event_time(ev, t0):.3f} s: {ev.get('event')}{name}")
            if len(listed) > 30:
                lines.append(f"- ... {len(listed) - 30} more events")
            gui.add_markdown("  \n".join(lines))
        self.slider.on_update(self._on_slider)
        self.play_button.on_click(lambda _e: self.toggle())
        # the whole run's TCP path, and markers at the tool where events happened
        idx = np.linspace(0, len(log.t) - 1, min(len(log.t), _MAX_PATH_POINTS)).round().astype(int)
        T = fk(viewer.model, log.q[idx]) @ viewer.T_tool0_tcp
        viewer.show_path(T[:, :3, 3])
        if camera is not None:
            self.camera_pose = frame_replay(viewer, log.q[idx], T[:, :3, 3], camera)
        # frames at the tool where task events happened (grip, release, pen up/down ...)
        timed = [ev for ev in log.events if isinstance(ev.get("t"), (int, float))]
        timed = [ev for ev in timed if ev.get("event") not in _UNMARKED_EVENTS]
        if timed:
            ev_T = [
                fk(viewer.model, log.q_at(_event_time(ev, t0))) @ viewer.T_tool0_tcp for ev in timed
            ]
            viewer.show_waypoints(ev_T)
        self.seek(t0)
        self._thread = threading.Thread(target=self._play_loop, name="urctl-replay", daemon=True)
        self._thread.start()

    @property
    def playing(self) -> bool:
        """True while playback runs."""
        return self._playing.is_set()

    @property
    def time(self) -> float:
        """The replay's current robot time (s)."""
        return self._t

    def seek(self, t: float) -> None:
        """Show the robot at log time ``t`` (s) and move the time slider there."""
        self._t = float(np.clip(t, self.log.t[0], self.log.t[-1]))
        self.viewer.update(self.log.q_at(self._t), self._t)
        step = self.slider.step
        v = float(np.clip(round(self._t / step) * step, self.slider.min, self.slider.max))
        if self.slider.value != v:
            self.slider.value = v  # its callback ignores server-side changes

    def play(self) -> None:
        """Start playback from the current time (from the start if at the end)."""
        if self._t >= self.log.t[-1]:
            self.seek(float(self.log.t[0]))
        self._playing.set()
        self.play_button.label = "Pause"

    def pause(self) -> None:
        """Stop playback at the current time."""
        self._playing.clear()
        self.play_button.label = "Play"

    def toggle(self) -> None:
        """Play if paused, pause if playing."""
        self.pause() if self.playing else self.play()

    def _on_slider(self, event: Any) -> None:
        if event.client is None:  # moved by playback
            return
        self.seek(float(self.slider.value))

    def _play_loop(self) -> None:
        period = self.viewer._period
        last = time.monotonic()
        while not self.viewer._closed.is_set():
            now = time.monotonic()
            if self._playing.is_set():
                speed = float(str(self.speed.value).rstrip("x"))
                t = self._t + (now - last) * speed
                if t >= self.log.t[-1]:
                    if self.loop.value:
                        t = float(self.log.t[0])
                    else:
                        t = float(self.log.t[-1])
                        self.pause()
                self.seek(t)
            last = now
            self.viewer._closed.wait(period)


#: The viewer's vertical field of view (degrees; the initial camera's) and the aspect ratio
#: a replay's camera is fitted for: 1, so a window wider than tall shows at least as much.
REPLAY_FOVY_DEG = 45.0
REPLAY_ASPECT = 1.0


def frame_replay(viewer: Any, q: Array, tcp_base: Array, view: str) -> Any:
    """Point the viewer's camera at a whole run: the TCP's path ``tcp_base`` (base, m) and the
    arm at every configuration of ``q`` inside the picture with a margin, looking from
    ``view`` (:data:`~urctl.backends.framing.VIEWS`: ``auto`` picks the direction that
    spreads the path out and frames it closest). Returns the
    :class:`~urctl.backends.framing.CameraPose`; the camera is the server's initial one, so
    every browser that connects gets it (and can still orbit)."""
    from urctl.backends.base import Framing
    from urctl.backends.framing import Framer, camera_axes
    from urctl.kinematics.fk import fk_all

    Tb = np.asarray(viewer.T_world_base, dtype=float)
    path = np.asarray(tcp_base, dtype=float).reshape(-1, 3)
    keep = path[:: max(1, len(path) // 200)]
    arms = (fk_all(viewer.model, q[:: max(1, len(q) // 50)])[:, :, :3, 3] @ Tb[:3, :3].T) + Tb[
        :3, 3
    ]
    framer = Framer(
        Framing.of(view, points=keep, paths=[path]),
        viewer.model,
        Tb,
        np.zeros((0, 3)),
        arms[0],
        [],
        (REPLAY_FOVY_DEG, REPLAY_ASPECT),
    )
    for arm in arms[1:]:
        framer.update(arm)
    pose = framer.pose
    _, up, _ = camera_axes(pose.azimuth, pose.elevation)
    cam = viewer.server.initial_camera
    cam.position = tuple(float(v) for v in pose.position())
    cam.look_at = tuple(float(v) for v in pose.lookat)
    cam.up = tuple(float(v) for v in up)
    cam.fov = math.radians(REPLAY_FOVY_DEG)
    return pose


def replay(
    run_dir: str | Path,
    port: int = 8080,
    *,
    model: str | URModel | None = None,
    host: str = "127.0.0.1",
    open_browser: bool = False,
    block: bool = True,
    autoplay: bool = False,
    camera: str | None = None,
) -> Replayer:
    """Serve a viewer that plays the run in ``run_dir`` (its ``log.jsonl``).

    Args:
        run_dir: a run folder holding ``log.jsonl`` (or the ``.jsonl`` file itself).
        port: the page's TCP port.
        model: the arm (name or model); default the one named in the run's metadata, else UR5.
        block: serve until Ctrl-C (then close; the KeyboardInterrupt goes on to the caller);
            ``False`` returns at once.
        autoplay: start playing immediately.
        camera: a view to frame the whole run from (``auto``, ``front``, ``side``, ``top``,
            ``iso``: :func:`frame_replay`); None keeps the viewer's own camera.

    Returns:
        The :class:`Replayer` (its ``viewer`` attribute is the :class:`Viewer`).
    """
    from urctl.viewer._viewer import Look, Viewer

    log = read_run_log(run_dir)
    if model is None:
        model = log.model_name or "ur5"
    m = get_model(model) if isinstance(model, str) else model
    viewer = Viewer(
        m,
        port=port,
        host=host,
        q=log.q[0],
        T_tool0_tcp=log.T_tool0_tcp,
        look=Look(open_browser=open_browser, goal_controls=False),
    )
    try:
        rep = Replayer(viewer, log, camera)
        if autoplay:
            rep.play()
    except Exception:
        viewer.close()
        raise
    if block:  # until the viewer closes; Ctrl-C (KeyboardInterrupt) reaches the caller
        try:
            viewer.wait_closed()
        finally:
            viewer.close()
    return rep
