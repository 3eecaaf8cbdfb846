"""ur_rtde's three interfaces, built lazily (``import urctl`` works without ur_rtde).

:class:`RtdeInterfaces` holds factories with ur_rtde's constructor signatures: the real
classes (:func:`ur_rtde_interfaces`) or a stand-in with the same calls (the tests'
``tests/rtde_standin.py``). :func:`open_connection` probes the ports and opens them;
:func:`library_error` turns an exception from a ur_rtde constructor into one line saying
what to check.
"""

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

from urctl.backends.rtde.capture import library_output
from urctl.backends.rtde.probe import CHECK_CONNECTION, probe_controller
from urctl.errors import BackendError, OptionalDependencyError

__all__ = [
    "Connection",
    "RtdeInterfaces",
    "library_error",
    "library_said",
    "one_line",
    "open_connection",
    "quiet",
    "rate_of",
    "series_of",
    "ur_rtde_interfaces",
]


class RtdeInterfaces(NamedTuple):
    """Factories with ur_rtde's constructor signatures: ``control(host, frequency)``,
    ``receive(host, frequency)``, ``io(host)``; e.g. the three ur_rtde classes.

    ``version(host)``, when given, answers the controller's software version
    ``(major, minor, bugfix, build)`` without a port probe (a stand-in's way of saying which
    controller it is); ur_rtde's own interfaces leave it ``None`` and the version comes from
    the probe's RTDE handshake.
    """

    control: Callable[..., Any]
    receive: Callable[..., Any]
    io: Callable[..., Any]
    version: Callable[[str], tuple[int, ...]] | None = None


def ur_rtde_interfaces() -> RtdeInterfaces:
    """The classes of the installed ur_rtde (the ``robot`` extra)."""
    try:
        import rtde_control
        import rtde_io
        import rtde_receive
    except ImportError:
        raise OptionalDependencyError("the robot backend", "robot", "rtde_control") from None
    return RtdeInterfaces(
        rtde_control.RTDEControlInterface,
        rtde_receive.RTDEReceiveInterface,
        rtde_io.RTDEIOInterface,
    )


def one_line(text: str) -> str:
    """``text`` with its line breaks folded into one line."""
    return " ".join(text.split())


def library_said(lines: list[str]) -> str:
    """What ur_rtde printed, as the tail of a one-line message (empty when nothing)."""
    if not lines:
        return ""
    uniq = list(dict.fromkeys(one_line(x) for x in lines if x.strip()))
    shown = " | ".join(uniq[-4:])
    return f" (ur_rtde printed: {shown})" if shown else ""


def library_error(
    host: str, part: str, exc: BaseException, said: list[str] | None = None
) -> BackendError:
    """A one-line BackendError for an exception from a ur_rtde constructor (with what the
    library printed meanwhile, ``said``)."""
    msg = one_line(str(exc)) or type(exc).__name__
    low = msg.lower()
    tail = library_said(said or [])
    err = _library_error(host, part, msg, low)
    return BackendError(f"{err}{tail}") if tail else err


def _library_error(host: str, part: str, msg: str, low: str) -> BackendError:
    if "remote control" in low:
        return BackendError(
            f"the robot at {host} is not in Remote Control: on the pendant (e-Series) switch "
            "to Remote Control (enable it under Settings > System > Remote Control first), "
            "then rerun"
        )
    if "could not connect" in low or "connection refused" in low:
        return BackendError(
            f"could not connect to the robot at {host} ({part} interface: {msg}): "
            f"{CHECK_CONNECTION}, and that URSim or the controller is running"
        )
    if "script" in low or "timeout" in low:
        return BackendError(
            f"the ur_rtde control script did not start on the robot at {host} ({msg}): check "
            "that the robot is powered on with the brakes released, in Remote Control, not in "
            "a protective or emergency stop, and that no other program holds the arm"
        )
    return BackendError(f"could not open the {part} interface to the robot at {host}: {msg}")


@dataclass(frozen=True)
class Connection:
    """The open ur_rtde interfaces and what was learnt about the controller.

    Attributes:
        ctrl, rcv, io: the control, receive and IO interfaces (``io`` ``None`` unless asked).
        rate_hz: the servo rate (Hz): given, or from the controller version (500 Hz for
            PolyScope 5+, 125 Hz for CB3, the rule ur_rtde itself uses); ``None`` when
            neither is known. Never ``getStepTime``: it answers 0.0 on its first call (the
            reply register is written after the real-time command returns) and always 0.0
            on CB3.
        controller_version: from the port probe (or the interfaces' ``version``), ``None``
            without one.
        series: ``"e"`` or ``"cb3"`` as detected, ``None`` when not detected.
        captured: the process's fd 1/2 are being captured for this connection
            (:data:`~urctl.backends.rtde.capture.library_output`, released on close).
        own: the interfaces are ur_rtde's own (not a stand-in): the controller's dashboard
            can be asked directly.
    """

    ctrl: Any
    rcv: Any
    io: Any
    rate_hz: float | None
    controller_version: tuple[int, ...] | None
    series: str | None
    captured: bool = False
    own: bool = False


def series_of(version: tuple[int, ...]) -> str:
    """``"e"`` for PolyScope 5+ (e-Series), ``"cb3"`` for 3.x (ur_rtde's own rule)."""
    return "e" if int(version[0]) > 3 else "cb3"


def rate_of(version: tuple[int, ...]) -> float:
    """The servo rate (Hz) of a controller of that version: 500 e-Series, 125 CB3."""
    return 500.0 if series_of(version) == "e" else 125.0


def quiet(fn: Callable[..., Any], *args: Any) -> Any:
    """``fn(*args)``, or ``None`` when it raises (a best-effort call while tearing down)."""
    try:
        return fn(*args)
    except Exception:
        return None


def open_connection(
    host: str,
    interfaces: RtdeInterfaces | tuple[Callable[..., Any], ...] | None,
    probe: bool | None,
    frequency: float | None,
    timeout_s: float,
    *,
    ports: tuple[int, int | None, int | None],
    with_io: bool,
    capture_output: bool | None = None,
) -> Connection:
    """Probe ``host``'s ports (when ``probe``; default: only for ur_rtde's own interfaces),
    then open the receive and control interfaces (and IO when ``with_io``) at ``frequency``
    (Hz; ``None`` = the rate of the controller's version, else ur_rtde's own choice).
    ``capture_output`` (default: for ur_rtde's own interfaces) captures what the library
    prints (:mod:`urctl.backends.rtde.capture`) from before its constructors run.

    ``interfaces`` ``None`` uses ``urctl.backends.rtde.INTERFACE_FACTORY`` when set, else
    ur_rtde. On a failure the interfaces opened so far are closed and a one-line
    :class:`~urctl.errors.BackendError` is raised.
    """
    if interfaces is None:
        # the hook lives on the package (tests monkeypatch urctl.backends.rtde's attribute)
        from urctl.backends import rtde as _package

        factory = _package.INTERFACE_FACTORY
        ifc = factory() if factory is not None else ur_rtde_interfaces()
        if probe is None:
            probe = factory is None
        own = factory is None
    else:
        ifc = RtdeInterfaces(*interfaces)
        probe = bool(probe)
        own = False
    capture = own if capture_output is None else bool(capture_output)
    version: tuple[int, ...] | None = None
    rate: float | None = float(frequency) if frequency is not None else None
    series: str | None = None
    if probe:
        rtde_port, dashboard_port, script_port = ports
        info = probe_controller(
            host,
            timeout_s,
            rtde_port=rtde_port,
            dashboard_port=dashboard_port,
            script_port=script_port,
        )
        version = info.version
    elif ifc.version is not None:
        got = quiet(ifc.version, host)
        if isinstance(got, tuple) and got and all(isinstance(v, int) for v in got):
            version = got
    if version is not None:
        series = series_of(version)
        if rate is None:
            rate = rate_of(version)
    if capture:
        library_output.acquire()
    try:
        return dataclasses.replace(
            _open(host, ifc, rate, version, series, with_io, capture), own=own
        )
    except BaseException:
        if capture:
            library_output.release()
        raise


def _open(
    host: str,
    ifc: RtdeInterfaces,
    rate: float | None,
    version: tuple[int, ...] | None,
    series: str | None,
    with_io: bool,
    capture: bool,
) -> Connection:
    def fail(part: str, exc: BaseException) -> BackendError:
        said = library_output.drain() if capture else []
        return library_error(host, part, exc, said)

    try:
        rcv = ifc.receive(host, -1.0 if rate is None else rate)
    except Exception as exc:  # ur_rtde raises RuntimeError; be broad for one clear line
        raise fail("receive", exc) from None
    try:
        ctrl = ifc.control(host, -1.0 if rate is None else rate)
    except Exception as exc:
        quiet(rcv.disconnect)
        raise fail("control", exc) from None
    io = None
    if with_io:
        try:
            io = ifc.io(host)
        except Exception as exc:
            quiet(ctrl.stopScript)
            quiet(ctrl.disconnect)
            quiet(rcv.disconnect)
            raise fail("IO", exc) from None
    return Connection(ctrl, rcv, io, rate, version, series, capture)
