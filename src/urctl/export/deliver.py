"""Where an exported program goes: written to a file (one a part) and, with ``send``, sent to
a controller's script port; what was delivered comes back as a summary (the JSON keys of
``--urscript`` and ``urctl export``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from urctl.backends.ports import SECONDARY_PORT
from urctl.errors import InvalidInputError
from urctl.export.urscript import ExportResult, send_parts

__all__ = ["ProgramTarget", "deliver"]


@dataclass(frozen=True)
class ProgramTarget:
    """Where a program goes.

    Attributes:
        path: the program file (a program of several parts: ``NAME_partN.script`` beside it).
        send: send it to the controller at ``host`` too.
        host: the controller's address (required with ``send``).
        port: the script port (30001, 30002 or 30003).
        speed: the fraction of the joint speed limits the program is timed at (None: a
            pick-and-place task file's ``speed``, else the simulated backends' default).
    """

    path: str
    send: bool = False
    host: str | None = None
    port: int = SECONDARY_PORT
    speed: float | None = None

    def check(self) -> None:
        """Refuse ``send`` without a host (before anything is planned)."""
        if self.send and not self.host:
            raise InvalidInputError("--send needs --host IP (the controller's address)")


def deliver(
    result: ExportResult,
    target: ProgramTarget,
    streamed_s: float,
    blends: list[Any],
    parts: bool = False,
) -> dict[str, Any]:
    """Write ``result`` to ``target.path`` (one file a part), send it with ``target.send``
    (one part at a time: a program sent while one runs replaces it, so each next part goes
    once the dashboard says the previous one has stopped) and return the summary;
    ``streamed_s``: the streamed plan's duration (s); ``parts``: the summary counts them.
    A target that cannot be sent to is refused before anything is written."""
    target.check()
    paths = _write(result.parts, Path(target.path))
    sent_to = None
    if target.send and target.host:
        send_parts(result.parts, target.host, target.port)
        sent_to = f"{target.host}:{target.port}"
    return {
        "program": [str(p) for p in paths],
        "sent_to": sent_to,
        "moves": sum(1 for it in result.items if it.kind.startswith("move")),
        **({"parts": len(result.parts)} if parts else {}),
        "program_duration_s": result.duration_s,
        "streamed_plan_s": streamed_s,
        "min_clearance_m": result.min_clearance_m,
        "radius_halvings": result.halvings,
        "blends": blends,
    }


def _write(parts: list[str], path: Path) -> list[Path]:
    path.parent.mkdir(parents=True, exist_ok=True)
    if len(parts) == 1:
        path.write_text(parts[0])
        return [path]
    out = []
    for i, text in enumerate(parts):
        p = path.with_name(f"{path.stem}_part{i + 1}{path.suffix}")
        p.write_text(text)
        out.append(p)
    return out
