"""``urctl controller`` / ``python -m urctl.controller``: the emulator's command line.

Serves RTDE (30004), the dashboard (29999), the script port (30003), the primary
interface (30001) and a fault/control port (30010) on ``--host``, with the MuJoCo
simulation (default) or the kinematic backend moving the arm. Prints one line with the
ports when ready; Ctrl-C (or SIGTERM, or ``quit`` on the control port) stops it (exit 130
on Ctrl-C, 0 otherwise).
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
from typing import Any, NoReturn

from urctl.errors import BackendError, InvalidInputError, UrctlError
from urctl.models import MODEL_NAMES

HELP = "run a UR controller emulator on localhost that ur_rtde programs can connect to"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2 (as urctl's parser)
        sys.stderr.write(f"urctl controller: error: {message} (see 'urctl controller --help')\n")
        raise SystemExit(2)


DESCRIPTION = (
    "Emulate a UR controller: RTDE 30004, dashboard 29999, script 30003, primary "
    "30001 and a fault/control port, with the simulated arm moving. Point a ur_rtde "
    "program at --host. Faults: protective-stop, emergency-stop, connection-drop[:S], "
    "rtde-drop[:S], program-stopped, remote-control-off, speed-slider[:FRACTION] (the "
    "underscore spelling is accepted too)."
)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="urctl controller", description=DESCRIPTION)
    add_arguments(p)
    return p


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The emulator's options, on its own parser or on ``urctl controller``'s."""
    p.add_argument(
        "--model",
        default="ur5e",
        metavar="NAME",
        help=f"robot model: {', '.join(MODEL_NAMES)} (default ur5e)",
    )
    p.add_argument(
        "--backend",
        choices=("sim", "kinematic"),
        default=None,
        help="what moves the arm: sim (MuJoCo, default when installed) or kinematic",
    )
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to serve on (any of 127.0.0.0/8 works locally; default 127.0.0.1)",
    )
    p.add_argument(
        "--version",
        dest="controller_version",
        default=None,
        metavar="X.Y.Z",
        help="controller (PolyScope) version reported (default 5.12.0 for e-Series, 3.15.7 for CB3)",
    )
    p.add_argument(
        "--calibration",
        default=None,
        metavar="FILE.toml",
        help="serve this calibrated model (cal.toml)",
    )
    p.add_argument(
        "--inject",
        action="append",
        default=[],
        metavar="KIND[:ARG]@T",
        help="raise a fault T s (robot time) after the first control script started; repeatable",
    )
    p.add_argument(
        "--unlock-delay",
        type=float,
        default=5.0,
        metavar="S",
        help="seconds after a protective stop before the dashboard unlocks it (default 5, as UR)",
    )
    p.add_argument(
        "--control-port",
        type=int,
        default=30010,
        metavar="PORT",
        help="fault/control line port (0: none)",
    )
    p.add_argument(
        "--realtime",
        action="store_true",
        help="run the control loop at real-time priority (SCHED_FIFO; needs the privilege)",
    )
    p.add_argument(
        "--tool",
        choices=("none", "gripper", "pen"),
        default="none",
        help="tool on the flange (default none); a gripper closes while its tool output is high",
    )
    p.add_argument(
        "--gripper-tool-output",
        type=int,
        default=0,
        metavar="N",
        help="tool digital output (0 or 1) that closes the gripper (default 0)",
    )
    p.add_argument(
        "--cube",
        default=None,
        metavar="X,Y,Z,RX,RY,RZ",
        help="put the 4 cm pick-and-place cube at this pose in base (m, rad; sim only)",
    )
    p.add_argument(
        "--paper",
        default=None,
        metavar="X,Y,Z,RX,RY,RZ,W,H",
        help="fix a paper sheet with its corner frame at this pose (m, rad), W x H m (sim only)",
    )
    p.add_argument(
        "--verbose", action="store_true", help="log every program start/stop and unemulated command"
    )
    p.add_argument("--viewer", action="store_true", help="show the arm in the browser viewer")
    p.add_argument("--viewer-port", type=int, default=8080, metavar="PORT")


def default_backend() -> str:
    """``sim`` when MuJoCo is installed, else ``kinematic``."""
    import importlib.util

    return "sim" if importlib.util.find_spec("mujoco") is not None else "kinematic"


def main(argv: list[str] | None = None, args: argparse.Namespace | None = None) -> int:
    """Run the controller until Ctrl-C, SIGTERM or ``quit``; the exit code (``args``: already
    parsed, by ``urctl controller``)."""
    if args is None:
        args = build_parser().parse_args(argv)
    # the controller's own log lines (faults, unknown commands) go to stderr, one per event
    level = (
        logging.DEBUG
        if os.environ.get("URCTL_DEBUG")
        else (logging.INFO if args.verbose else logging.WARNING)
    )
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("urctl controller: %(message)s"))
    log = logging.getLogger("urctl.controller")
    log.addHandler(handler)
    log.setLevel(level)
    log.propagate = False
    try:
        return run(args)
    except UrctlError as exc:
        msg = str(exc).replace("\n", " ")
        sys.stderr.write(f"urctl: error: {msg}\n")
        return exc.exit_code
    except KeyboardInterrupt:
        sys.stderr.write("urctl controller: interrupted; stopped\n")
        return 130


def run(args: argparse.Namespace) -> int:
    from urctl.controller import Cell, Serving, build_controller, parse_injection

    injections = [parse_injection(s) for s in args.inject]
    if args.unlock_delay < 0:
        raise InvalidInputError("--unlock-delay must be >= 0 seconds")
    backend = args.backend or default_backend()
    cell = Cell(
        model=args.model,
        backend=backend,
        calibration=args.calibration,
        tool=args.tool,
        gripper_tool_output=args.gripper_tool_output,
        cube=_cube(args.cube),
        paper=_paper(args.paper),
    )
    serving = Serving(
        host=args.host,
        version=args.controller_version,
        injections=injections,
        unlock_delay=args.unlock_delay,
        control_port=args.control_port,
        realtime=args.realtime,
    )
    ctl = build_controller(cell, serving)
    try:
        ctl.start()
    except OSError as exc:
        ctl.robot.close()
        raise BackendError(
            f"cannot serve on {args.host}: {exc.strerror or exc}; is another controller "
            "(or URSim) running there? Pick another --host such as 127.0.0.2"
        ) from None
    viewer = _start_viewer(args, ctl)
    ports = ", ".join(f"{k} {v}" for k, v in ctl.ports().items())
    # the handler before the ready line: a client may send SIGTERM as soon as it reads it
    previous = signal.signal(signal.SIGTERM, lambda *_: ctl.request_stop())
    print(f"urctl controller: {ctl.model.name} ({backend}) on {args.host}: {ports}", flush=True)
    try:
        while not ctl.wait(0.2):
            pass
        if ctl.error:
            sys.stderr.write(
                f"urctl: internal error: {ctl.error} (set URCTL_DEBUG=1 for the traceback)\n"
            )
            return 4
    except KeyboardInterrupt:
        sys.stderr.write("urctl controller: interrupted; stopped\n")
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
        if viewer is not None:
            viewer.close()
        ctl.close()
    return 0


def _numbers(text: str, option: str, spelled: str) -> list[float]:
    """The comma-separated numbers of ``option``, one per name before the units of
    ``spelled`` (``"X,Y,Z (m)"``: three)."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != len(spelled.split(" ")[0].split(",")):
        raise InvalidInputError(f"{option} {text!r}: write {spelled}")
    return values


def _cube(text: str | None) -> list[float] | None:
    return None if text is None else _numbers(text, "--cube", "X,Y,Z,RX,RY,RZ (m, rad)")


def _paper(text: str | None) -> tuple[list[float], float, float] | None:
    if text is None:
        return None
    values = _numbers(text, "--paper", "X,Y,Z,RX,RY,RZ,WIDTH,HEIGHT (m, rad)")
    return values[:6], values[6], values[7]


def _start_viewer(args: argparse.Namespace, ctl: Any) -> Any:
    """The browser viewer fed from the arm's joints at 20 Hz, when ``--viewer`` was given."""
    if not args.viewer:
        return None
    from urctl.viewer import Look, Viewer, check_port_free

    check_port_free("127.0.0.1", args.viewer_port)
    viewer = Viewer(ctl.model, port=args.viewer_port, look=Look(open_browser=True))

    def feed() -> None:
        while not ctl.wait(0.05):
            viewer.update(ctl.robot.q(), ctl.robot_time)

    threading.Thread(target=feed, name="viewer-feed", daemon=True).start()
    return viewer


if __name__ == "__main__":
    raise SystemExit(main())
