"""Replay a finished run's ``log.jsonl`` in the viewer, with a time slider and play/pause.

The log is JSON Lines. Control-sample lines carry ``"t"`` (robot time, s) and ``"q"``
(6 measured joint angles, rad), e.g. ``{"t": 0.002, "q": [...], "q_cmd": [...]}``; event
lines carry ``"event"``, e.g. ``{"t": 1.23, "event": "grip"}``. Unknown keys are ignored,
and so is a truncated (unparsable) last line, as left by a run that was killed.
"""

from __future__ import annotations

import json
import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from urctl.errors import InvalidInputError
from urctl.kinematics.fk import fk
from urctl.models import URModel
from urctl.models import model as get_model

__all__ = ["Replayer", "RunLog", "read_run_log", "replay"]

Array = NDArray[np.float64]

#: Playback speeds offered in the GUI (multiples of real time).
SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x")
#: Most TCP path points drawn for a replayed run (the log is subsampled to this).
_MAX_PATH_POINTS = 4000


@dataclass
class RunLog:
    """A run log read from disk.

    Attributes:
        t: sample times ``(n,)`` in seconds, non-decreasing.
        q: measured joint angles ``(n, 6)`` in radians.
        events: event records (dicts with at least ``t`` and ``event``), oldest first.
        skipped_lines: lines that were not valid JSON (a truncated last line, typically).
        model_name: the model named in the run folder's metadata, if any.
        T_tool0_tcp: the tool offset (4x4, m) if the log names one: an event with
            ``"T_tool0_tcp"`` (4x4 nested list) or ``"tool"`` (``"gripper"``, ``"pen"``,
            ``"none"``: urctl's standard tools); else ``None`` (drawn at tool0).
    """

    t: Array
    q: Array
    events: list[dict[str, Any]] = field(default_factory=list)
    skipped_lines: int = 0
    model_name: str | None = None
    T_tool0_tcp: Array | None = None

    def q_at(self, t: float) -> Array:
        """Joint angles (rad) at time ``t`` (s), linearly interpolated, clamped to the run."""
        if len(self.t) == 1 or t <= self.t[0]:
            return self.q[0].copy()
        if t >= self.t[-1]:
            return self.q[-1].copy()
        i = int(np.searchsorted(self.t, t, side="right"))
        t0, t1 = self.t[i - 1], self.t[i]
        s = 0.0 if t1 <= t0 else (t - t0) / (t1 - t0)
        return self.q[i - 1] + s * (self.q[i] - self.q[i - 1])


def read_run_log(run_dir: str | Path) -> RunLog:
    """Read ``run_dir/log.jsonl`` (or a ``.jsonl`` file given directly).

    Raises:
        InvalidInputError: the folder or log is missing, a line in the middle is not JSON,
            or the log has no joint samples.
    """
    path = Path(run_dir)
    log_path = path / "log.jsonl" if path.is_dir() else path
    if not log_path.is_file():
        raise InvalidInputError(f"no run log at {log_path}; pass a run folder that has log.jsonl")
    lines = log_path.read_text(encoding="utf-8", errors="replace").splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    ts: list[float] = []
    qs: list[list[float]] = []
    events: list[dict[str, Any]] = []
    skipped = 0
    for k, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            if k == len(lines) - 1:
                skipped += 1  # truncated last line of a killed run
                continue
            raise InvalidInputError(f"{log_path}:{k + 1} is not valid JSON") from None
        if not isinstance(rec, dict):
            continue
        if "event" in rec:
            events.append(rec)
            continue
        q, t = rec.get("q"), rec.get("t")
        if isinstance(q, list) and len(q) == 6 and isinstance(t, (int, float)):
            try:
                qa = [float(v) for v in q]
            except (TypeError, ValueError):
                continue
            if all(math.isfinite(v) for v in qa) and math.isfinite(t):
                ts.append(float(t))
                qs.append(qa)
    if not ts:
        raise InvalidInputError(f"{log_path} has no joint samples (lines with 't' and 'q')")
    t_arr = np.asarray(ts)
    order = np.argsort(t_arr, kind="stable")
    model_name = None
    for meta_name in ("run.json", "meta.json", "report.json"):
        meta = path / meta_name if path.is_dir() else None
        if meta is not None and meta.is_file():
            try:
                data = json.loads(meta.read_text(encoding="utf-8"))
            except (OSError, json.JSONDecodeError):
                continue
            name = data.get("model") if isinstance(data, dict) else None
            if isinstance(name, dict):
                name = name.get("name")
            if isinstance(name, str):
                model_name = name
                break
    if model_name is None:  # the run's own "start" event names it
        for ev in events:
            if isinstance(ev.get("model"), str):
                model_name = ev["model"]
                break
    return RunLog(
        t_arr[order], np.asarray(qs)[order], events, skipped, model_name, _tool_offset(events)
    )


def _tool_offset(events: list[dict[str, Any]]) -> Array | None:
    """The TCP offset an event of the log names (see :class:`RunLog`), or None."""
    from urctl.backends.base import GRIPPER, NO_TOOL, PEN

    tools = {"gripper": GRIPPER, "pen": PEN, "none": NO_TOOL}
    for ev in events:
        T = ev.get("T_tool0_tcp")
        if T is not None:
            arr = np.asarray(T, dtype=np.float64)
            if arr.shape == (4, 4) and np.all(np.isfinite(arr)):
                return arr
        name = ev.get("tool")
        if isinstance(name, str) and name.lower() in tools:
            return np.array(tools[name.lower()].T_tool0_tcp)
    return None


#: Events not marked in the scene (bookkeeping, not something the tool did).
_UNMARKED_EVENTS = frozenset({"log_start", "start", "end"})


def _event_time(ev: dict[str, Any], default: float) -> float:
    t = ev.get("t")
    return float(t) if isinstance(t, (int, float)) and math.isfinite(t) else default


class Replayer:
    """Time slider, play/pause and speed controls that drive a :class:`Viewer` from a log."""

    def __init__(self, viewer: Any, log: RunLog) -> None:
        self.viewer = viewer
        self.log = log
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


def replay(
    run_dir: str | Path,
    port: int = 8080,
    *,
    model: str | URModel | None = None,
    host: str = "127.0.0.1",
    open_browser: bool = False,
    block: bool = True,
    autoplay: bool = False,
) -> Replayer:
    """Serve a viewer that plays the run in ``run_dir`` (its ``log.jsonl``).

    Args:
        run_dir: a run folder holding ``log.jsonl`` (or the ``.jsonl`` file itself).
        port: the page's TCP port.
        model: the arm (name or model); default the one named in the run's metadata, else UR5.
        block: serve until Ctrl-C (then close and return); ``False`` returns at once.
        autoplay: start playing immediately.

    Returns:
        The :class:`Replayer` (its ``viewer`` attribute is the :class:`Viewer`).
    """
    from urctl.viewer._viewer import Viewer

    log = read_run_log(run_dir)
    if model is None:
        model = log.model_name or "ur5"
    m = get_model(model) if isinstance(model, str) else model
    viewer = Viewer(
        m,
        port=port,
        host=host,
        open_browser=open_browser,
        q=log.q[0],
        T_tool0_tcp=log.T_tool0_tcp,
        goal_controls=False,
    )
    try:
        rep = Replayer(viewer, log)
        if autoplay:
            rep.play()
    except Exception:
        viewer.close()
        raise
    if block:
        try:
            viewer.wait_closed()
        except KeyboardInterrupt:
            pass
        finally:
            viewer.close()
    return rep
