"""Raw controller probing from Python, with socket timeouts (no ur_rtde involved).

ur_rtde's constructors hold the GIL and can block indefinitely on a port that accepts but
does not answer, so :func:`probe_controller` checks the three ports a UR controller serves
first: an RTDE protocol handshake on 30004 (protocol version 2, then the controller
version), the dashboard server's banner on 29999 and a connect to the script port 30003.
Every failure is a one-line :class:`~urctl.errors.BackendError` naming the host, the port
and what to check.
"""

from __future__ import annotations

import socket
import struct
import time as _time
from dataclasses import dataclass

from urctl.backends.ports import DASHBOARD_PORT, RTDE_PORT, SCRIPT_PORT
from urctl.errors import BackendError

__all__ = [
    "CHECK_CONNECTION",
    "DASHBOARD_PORT",
    "RTDE_PORT",
    "SCRIPT_PORT",
    "ControllerInfo",
    "probe_controller",
]


@dataclass(frozen=True)
class ControllerInfo:
    """What the port probe learnt: the controller's software version (``major`` 3 = CB3,
    5+ = e-Series) and how long the probe took (s)."""

    host: str
    version: tuple[int, int, int, int]
    elapsed_s: float

    @property
    def series(self) -> str:
        """``"e"`` (PolyScope 5+, 500 Hz) or ``"cb3"`` (PolyScope 3, 125 Hz)."""
        return "e" if self.version[0] > 3 else "cb3"

    @property
    def rate_hz(self) -> float:
        """The controller's servo rate (Hz), as ur_rtde picks it."""
        return 500.0 if self.series == "e" else 125.0


CHECK_CONNECTION = (
    "check the IP address and the network cable, that the robot (or URSim) is powered on "
    "and reachable (ping it)"
)


def _connect_error(
    host: str, port: int, what: str, exc: BaseException, timeout: float
) -> BackendError:
    """One line naming the host, the port and what to check, for a socket error."""
    if isinstance(exc, socket.gaierror):
        return BackendError(
            f"cannot resolve the robot host {host!r}; check the name or use its IP address"
        )
    if isinstance(exc, ConnectionRefusedError):
        return BackendError(
            f"nothing is listening at {host}:{port} ({what}; connection refused): "
            f"{CHECK_CONNECTION}, and that the controller has finished booting "
            "(URSim: start it and publish ports 30001-30004 and 29999)"
        )
    if isinstance(exc, (socket.timeout, TimeoutError)):
        return BackendError(
            f"no answer from {host}:{port} ({what}) within {timeout:.1f} s: {CHECK_CONNECTION}"
        )
    reason = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
    return BackendError(f"cannot reach {host}:{port} ({what}: {reason}): {CHECK_CONNECTION}")


def _recv_exact(sock: socket.socket, n: int) -> bytes:
    buf = b""
    while len(buf) < n:
        chunk = sock.recv(n - len(buf))
        if not chunk:
            raise ConnectionResetError("connection closed by the peer")
        buf += chunk
    return buf


def _rtde_request(sock: socket.socket, kind: int, payload: bytes = b"") -> bytes:
    """Send one RTDE packet (``>HB`` size/type header) and return the payload of the reply
    of the same type (other packets, e.g. text messages, are skipped)."""
    sock.sendall(struct.pack(">HB", 3 + len(payload), kind) + payload)
    for _ in range(16):
        size, got = struct.unpack(">HB", _recv_exact(sock, 3))
        body = _recv_exact(sock, size - 3) if size > 3 else b""
        if got == kind:
            return body
    raise ConnectionError(f"no RTDE reply of type {kind}")


_RTDE_REQUEST_PROTOCOL_VERSION = 86  # 'V'
_RTDE_GET_URCONTROL_VERSION = 118  # 'v'


def probe_controller(
    host: str,
    timeout_s: float = 5.0,
    *,
    rtde_port: int = RTDE_PORT,
    dashboard_port: int | None = DASHBOARD_PORT,
    script_port: int | None = SCRIPT_PORT,
) -> ControllerInfo:
    """Check from Python, with socket timeouts, that a UR controller answers at ``host``.

    Does an RTDE handshake on ``rtde_port`` (protocol version 2, then the controller
    version), reads the dashboard server's banner on ``dashboard_port`` and connects to
    ``script_port`` (``None`` skips a port). All three within ``timeout_s`` seconds in
    total. Raises :class:`~urctl.errors.BackendError` with a one-line message naming the
    host, the port and what to check.
    """
    t0 = _time.monotonic()
    deadline = t0 + float(timeout_s)

    def left() -> float:
        return max(0.05, deadline - _time.monotonic())

    connected = False
    try:
        with socket.create_connection((host, rtde_port), timeout=left()) as s:
            connected = True
            s.settimeout(left())
            accepted = _rtde_request(s, _RTDE_REQUEST_PROTOCOL_VERSION, struct.pack(">H", 2))
            if not accepted or accepted[0] != 1:
                raise BackendError(
                    f"the controller at {host}:{rtde_port} refused RTDE protocol version 2; "
                    "update PolyScope (3.4+ / 5.x) or use an older ur_rtde"
                )
            s.settimeout(left())
            body = _rtde_request(s, _RTDE_GET_URCONTROL_VERSION)
            if len(body) < 16:
                raise ConnectionError("short controller-version reply")
            version = tuple(int(v) for v in struct.unpack(">IIII", body[:16]))
    except BackendError:
        raise
    except (OSError, struct.error) as exc:
        if not connected:
            raise _connect_error(host, rtde_port, "RTDE", exc, timeout_s) from None
        raise BackendError(
            f"{host}:{rtde_port} accepted the connection but did not answer the RTDE handshake "
            f"within {timeout_s:.1f} s: is it a UR controller (or URSim)? check the IP address "
            "and that no firewall or proxy sits in between"
        ) from None
    if dashboard_port is not None:
        try:
            with socket.create_connection((host, dashboard_port), timeout=left()) as s:
                s.settimeout(left())
                banner = s.recv(256)
                if not banner:
                    raise ConnectionResetError("closed")
        except OSError as exc:
            raise _connect_error(host, dashboard_port, "dashboard server", exc, timeout_s) from None
    if script_port is not None:
        try:
            with socket.create_connection((host, script_port), timeout=left()):
                pass
        except OSError as exc:
            raise _connect_error(host, script_port, "script interface", exc, timeout_s) from None
    return ControllerInfo(host, version, _time.monotonic() - t0)  # type: ignore[arg-type]
