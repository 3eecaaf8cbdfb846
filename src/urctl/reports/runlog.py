"""The run log: one JSON Lines file per run (``log.jsonl``), its writer and its readers.

Schema, one JSON object a line:

- a control sample: ``{"t": s, "q": [6 rad], "q_cmd": [6 rad], "pe": m, "re": 1}`` (robot
  time, measured and commanded joint angles, position and rotation error to the goal; an
  error is ``null`` where none is defined);
- an event: ``{"t": s or null, "event": kind, ...}`` with the event's own fields (``start``
  names the ``model`` and the ``tool``, ``stroke_done`` the ``stroke`` and its ``trace_mm``,
  ``fault`` the fault's ``kind``, ...). The first line is a ``log_start`` event.

Every line is flushed as written, so a killed run leaves a log whose only damage is a
truncated last line; both readers skip it. :func:`read_log` gives the raw records (what
``draw --resume`` and the tests read); :func:`read_run_log` the joint samples as arrays, for
the viewer's replay.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np
from numpy.typing import NDArray

from urctl.errors import InvalidInputError
from urctl.reports.jsonable import jsonable

__all__ = ["LOG_NAME", "REPORT_NAME", "RunLog", "RunLogger", "read_log", "read_run_log"]

Array = NDArray[np.float64]

#: The log's file name inside a run folder.
LOG_NAME = "log.jsonl"
#: The run's report inside a run folder (it names the ``model`` the run used).
REPORT_NAME = "report.json"


class RunLogger:
    """Append-only JSON Lines log of a run.

    Control samples (``{"t", "q", "q_cmd", "pe", "re"}``) are written at most ``rate_hz``
    times per robot second; events (``{"t", "event": kind, ...}``) always. Every line is
    flushed to the OS as written.
    """

    def __init__(self, path: str | Path, rate_hz: float = 50.0) -> None:
        self.path = Path(path)
        self.period = 1.0 / rate_hz if rate_hz > 0 else 0.0
        self._f: TextIO | None = open(self.path, "a", encoding="utf-8", buffering=1)
        self._next_t = -np.inf
        self.lines = 0
        self.event("log_start", wall_time=time.time())

    def _write(self, obj: dict[str, Any]) -> None:
        if self._f is None:
            return
        self._f.write(json.dumps(obj, separators=(",", ":")) + "\n")
        self._f.flush()
        self.lines += 1

    def sample(
        self, t: float, q: Any, q_cmd: Any, pe: float, re: float, force: bool = False
    ) -> None:
        if not force and t < self._next_t:
            return
        self._next_t = t + self.period
        self._write(
            {
                "t": round(float(t), 6),
                "q": [round(float(x), 7) for x in q],
                "q_cmd": [round(float(x), 7) for x in q_cmd],
                "pe": float(pe) if np.isfinite(pe) else None,
                "re": float(re) if np.isfinite(re) else None,
            }
        )

    def __call__(self, t: float, q: Any, q_cmd: Any, pe: float, re: float) -> None:
        self.sample(t, q, q_cmd, pe, re)

    def event(self, kind: str, t: float | None = None, **data: Any) -> None:
        rec: dict[str, Any] = {"t": None if t is None else round(float(t), 6), "event": kind}
        rec.update(jsonable(data))
        self._write(rec)

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None


def read_log(path: str | Path) -> list[dict[str, Any]]:
    """Lines of a run log; a truncated last line (killed process) is skipped."""
    out = []
    with open(path, encoding="utf-8") as f:
        for line in f:
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    return out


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
    """Read ``run_dir/log.jsonl`` (or a ``.jsonl`` file given directly) as arrays.

    The model comes from the run folder's ``report.json`` if it names one, else from the
    log's first event with a ``model`` field (the ``start`` event).

    Raises:
        InvalidInputError: the folder or log is missing, a line in the middle is not JSON,
            or the log has no joint samples.
    """
    path = Path(run_dir)
    log_path = path / LOG_NAME if path.is_dir() else path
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
    model_name = _report_model(path / REPORT_NAME) if path.is_dir() else None
    if model_name is None:  # the run's own "start" event names it
        for ev in events:
            if isinstance(ev.get("model"), str):
                model_name = ev["model"]
                break
    return RunLog(
        t_arr[order], np.asarray(qs)[order], events, skipped, model_name, _tool_offset(events)
    )


def _report_model(report: Path) -> str | None:
    """The model name a run's report gives (``"model": name`` or ``{"name": name}``)."""
    if not report.is_file():
        return None
    try:
        data = json.loads(report.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    name = data.get("model") if isinstance(data, dict) else None
    if isinstance(name, dict):
        name = name.get("name")
    return name if isinstance(name, str) else None


def _tool_offset(events: list[dict[str, Any]]) -> Array | None:
    """The TCP offset an event of the log names (see :class:`RunLog`), or None."""
    from urctl.tools import TOOLS_BY_NAME

    tools = TOOLS_BY_NAME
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
