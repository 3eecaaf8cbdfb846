"""``urctl view``: the browser 3D viewer (``urctl[viewer]``), live or replaying a run; and the
``--viewer`` options of the run commands (``move``, ``pick-place``, ``draw``).

A run's viewer prints its address on stderr (a headless shell has no browser to open),
``--no-browser`` does not try to open one, and ``--keep-viewer`` keeps it serving after the
run (its report printed) until Ctrl-C: :func:`start_run_viewer` starts it,
:func:`release_run_viewer` closes it at the end of the run unless it is kept, and
:func:`hold_kept_viewers` (called by ``urctl``'s entry point once the command returned)
serves the kept ones until Ctrl-C.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from urctl.models import MODEL_NAMES

#: Default TCP port of the viewer (``urctl view --port``, ``--viewer-port``).
DEFAULT_PORT = 8080

#: Run viewers started with ``--keep-viewer`` (by id), and those whose run ended and that
#: :func:`hold_kept_viewers` serves.
_KEEP_IDS: set[int] = set()
_KEPT: list[Any] = []


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "view", help="serve the browser 3D viewer (robot, frames, goal gizmo, replays)"
    )
    p.add_argument(
        "--model",
        default=None,
        metavar="NAME",
        help=f"robot model: {', '.join(MODEL_NAMES)} (default ur5, or the run's)",
    )
    p.add_argument(
        "--port",
        type=int,
        default=DEFAULT_PORT,
        help=f"HTTP port on 127.0.0.1 (default {DEFAULT_PORT})",
    )
    p.add_argument(
        "--no-browser", action="store_true", help="do not open a browser window; print the URL"
    )
    p.add_argument("--run", default=None, metavar="DIR", help="replay a finished run's log.jsonl")
    from urctl.cli.common import add_scene

    add_scene(p)
    p.set_defaults(func=cmd_view)


def cmd_view(args: argparse.Namespace) -> int:
    from urctl.errors import InvalidInputError

    if not (1 <= args.port <= 65535):
        raise InvalidInputError(f"--port must be 1-65535, got {args.port}")
    from urctl.cli.common import load_scene
    from urctl.viewer import run_view

    scene = load_scene(args)
    return int(run_view(args.model, args.port, args.no_browser, args.run, scene=scene))


# ---------------------------------------------------------------- --viewer on run commands


def add_viewer_options(p: argparse.ArgumentParser) -> None:
    """``--viewer``, ``--viewer-port``, ``--no-browser``, ``--keep-viewer`` of a run command."""
    g = p.add_argument_group("browser viewer (urctl[viewer])")
    g.add_argument(
        "--viewer",
        action="store_true",
        help="show the run live in the browser 3D viewer; its URL is printed on stderr",
    )
    g.add_argument(
        "--viewer-port",
        type=int,
        default=DEFAULT_PORT,
        metavar="PORT",
        help=f"the viewer's HTTP port on 127.0.0.1 (default {DEFAULT_PORT})",
    )
    g.add_argument(
        "--no-browser",
        action="store_true",
        help="with --viewer: do not open a browser window (headless shells, remote use)",
    )
    g.add_argument(
        "--keep-viewer",
        action="store_true",
        help="keep the viewer serving after the run until Ctrl-C (implies --viewer)",
    )


def viewer_wanted(args: Any) -> bool:
    """Whether ``args`` (parsed arguments or :class:`~urctl.cli.common.RunOptions`) asks for
    the live viewer: ``--viewer`` or ``--keep-viewer``."""
    return bool(getattr(args, "viewer", False) or getattr(args, "keep_viewer", False))


def start_run_viewer(args: Any, model: Any, T_tool0_tcp: Any = None) -> Any:
    """The live viewer of a run when asked for (see :func:`viewer_wanted`), else None.

    Checks the port first (exit 2 with ``port P is in use; pass --port N``), opens a browser
    unless ``--no-browser``, and prints the address on stderr (stdout may carry ``--json``).
    """
    if not viewer_wanted(args):
        return None
    from urctl.errors import InvalidInputError
    from urctl.viewer import Viewer, check_port_free

    port = int(getattr(args, "viewer_port", DEFAULT_PORT) or DEFAULT_PORT)
    if not (1 <= port <= 65535):
        raise InvalidInputError(f"--viewer-port must be 1-65535, got {port}")
    check_port_free("127.0.0.1", port)
    no_browser = bool(getattr(args, "no_browser", False))
    viewer = Viewer(model, port=port, open_browser=not no_browser, T_tool0_tcp=T_tool0_tcp)
    keep = bool(getattr(args, "keep_viewer", False))
    if keep:
        _KEEP_IDS.add(id(viewer))
    after = "kept up after the run until Ctrl-C" if keep else "closes when the run ends"
    print(f"urctl viewer: {viewer.url} ({after})", file=sys.stderr, flush=True)
    return viewer


def release_run_viewer(viewer: Any, interrupted: bool = False) -> None:
    """End of a run: close ``viewer`` now, or keep it for :func:`hold_kept_viewers` when the
    run asked for ``--keep-viewer`` (never after Ctrl-C: the user asked to stop)."""
    if viewer is None:
        return
    keep = id(viewer) in _KEEP_IDS
    _KEEP_IDS.discard(id(viewer))
    if keep and not interrupted:
        _KEPT.append(viewer)
        return
    viewer.close()


def hold_kept_viewers() -> None:
    """Serve the viewers kept by ``--keep-viewer`` until Ctrl-C, then close them.

    Returns at once when there are none. Called by ``urctl``'s entry point after the command
    returned (its report and any error line are printed by then).
    """
    if not _KEPT:
        return
    kept = list(_KEPT)
    _KEPT.clear()
    urls = ", ".join(v.url for v in kept)
    try:  # Ctrl-C may come as soon as the line is out, even before print() returns
        print(
            f"urctl viewer: the run is over; still serving {urls} (Ctrl-C to stop)",
            file=sys.stderr,
            flush=True,
        )
        kept[0].wait_closed()
    except KeyboardInterrupt:
        pass
    finally:
        for v in kept:
            v.close()
