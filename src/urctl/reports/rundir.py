"""Run folders: a fresh output directory per run, an append-only JSON Lines log written as the
run goes (flushed line by line, so a killed process leaves a readable log), and reports
written atomically (temporary file, then rename) so no half-written report ever exists."""

from __future__ import annotations

import datetime as _dt
import json
import os
import time
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from urctl.errors import InvalidInputError

__all__ = ["RunLogger", "make_run_dir", "write_json_atomic"]


def make_run_dir(out: str | None, kind: str, root: str = "runs") -> Path:
    """The output folder: ``out`` if given (created), else a fresh ``runs/<kind>-<time>``.

    Checks it is writable before any motion, with a clear error otherwise.
    """
    if out:
        p = Path(out)
    else:
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        p = Path(root) / f"{kind}-{stamp}"
        n = 1
        while p.exists():
            n += 1
            p = Path(root) / f"{kind}-{stamp}-{n}"
    try:
        p.mkdir(parents=True, exist_ok=True)
        probe = p / ".write-test"
        probe.write_text("ok")
        probe.unlink()
    except OSError as exc:
        raise InvalidInputError(
            f"cannot write to output folder {str(p)!r} ({exc.strerror or exc}); pass --out DIR with a writable folder"
        ) from None
    return p


def _clean(obj: Any) -> Any:
    from urctl.cli.output import _clean as clean  # same conversion as the CLI's JSON

    return clean(obj)


def write_json_atomic(path: str | Path, obj: Any) -> Path:
    """Write ``obj`` as JSON to ``path`` atomically (write ``path.tmp``, fsync, rename)."""
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    try:
        text = json.dumps(_clean(obj), indent=2, allow_nan=False) + "\n"
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return p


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
        rec.update(_clean(data))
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
