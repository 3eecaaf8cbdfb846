"""The UR dashboard server (port 29999) from Python, with socket timeouts (no ur_rtde).

Used where ur_rtde cannot be trusted to answer in time: after a lost connection
(:meth:`~urctl.backends.rtde.RtdeRobot.close` stops the program with ``stop`` and confirms
with ``programState`` that no script is left running) and to explain a program-stopped fault
(``is in remote control``). Each call opens its own connection, reads the banner, sends one
line and reads one line back, all within ``timeout_s``.
"""

from __future__ import annotations

import socket
import time as _time

from urctl.backends.ports import DASHBOARD_PORT

__all__ = ["dashboard_command", "program_running", "remote_control", "stop_program"]

#: How long (s) one dashboard query may take in :func:`stop_program`.
QUERY_TIMEOUT_S = 0.25
#: How often (s) :func:`stop_program` asks a dashboard that did not answer again.
RETRY_S = 0.05


def dashboard_command(
    host: str, command: str, port: int = DASHBOARD_PORT, timeout_s: float = 0.3
) -> str | None:
    """Send ``command`` to the dashboard server at ``host:port`` and return its one-line
    reply (stripped), or ``None`` when the server did not answer within ``timeout_s``."""
    deadline = _time.monotonic() + timeout_s

    def left() -> float:
        return max(0.01, deadline - _time.monotonic())

    try:
        with socket.create_connection((host, port), timeout=left()) as s:
            f = s.makefile("rb")
            s.settimeout(left())
            f.readline()  # "Connected: Universal Robots Dashboard Server"
            s.sendall(command.encode() + b"\n")
            s.settimeout(left())
            line = f.readline()
    except OSError:
        return None
    if not line:
        return None
    return line.decode("utf-8", errors="replace").strip()


def program_running(host: str, port: int = DASHBOARD_PORT, timeout_s: float = 0.3) -> bool | None:
    """Whether the controller runs a program (``programState`` says ``PLAYING`` or
    ``PAUSED``); ``None`` when the dashboard did not answer."""
    reply = dashboard_command(host, "programState", port, timeout_s)
    if reply is None:
        return None
    word = reply.split()[0].upper() if reply.split() else ""
    if word in ("PLAYING", "PAUSED"):
        return True
    if word == "STOPPED":
        return False
    return None


def remote_control(host: str, port: int = DASHBOARD_PORT, timeout_s: float = 0.3) -> bool | None:
    """The answer to ``is in remote control`` (``None``: no clear answer)."""
    reply = dashboard_command(host, "is in remote control", port, timeout_s)
    if reply is None:
        return None
    low = reply.strip().lower()
    if low.startswith("true"):
        return True
    if low.startswith("false"):
        return False
    return None


def stop_program(host: str, port: int, t_end: float) -> bool | None:
    """Stop the running program: ``stop`` unless ``programState`` already says STOPPED, and
    ask again until it does, until ``t_end`` (``time.monotonic()``). A dashboard that does
    not answer (the link still down) is asked again every :data:`RETRY_S`, so a link back
    within the budget gets its program stopped. Whether the program was seen stopped
    (``None``: the dashboard never answered)."""
    seen: bool | None = None
    while True:
        left = t_end - _time.monotonic()
        if left <= 0.02:
            return seen
        to = min(QUERY_TIMEOUT_S, left / 2)
        running = program_running(host, port, to)
        if running is False:
            return True
        if running is None:  # no answer: the link may come back within the budget
            _time.sleep(min(RETRY_S, max(0.0, t_end - _time.monotonic())))
            continue
        seen = False
        left = t_end - _time.monotonic()
        if left <= 0.02:
            return seen
        dashboard_command(host, "stop", port, min(to, left))
