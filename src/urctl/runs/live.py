"""What watches a run while it runs: the live browser viewer, the video, the observers.

The viewer is ``urctl[viewer]`` (viser), imported only when asked for; its address goes to
stderr (stdout may carry ``--json``). A viewer kept by ``--keep-viewer`` is served after the
command returned (:func:`hold_kept_viewers`, called by ``urctl``'s entry point).
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

from urctl.backends.base import Framing, SupportsVideo, Video
from urctl.errors import InvalidInputError
from urctl.models import URModel
from urctl.runs.options import RunOptions

if TYPE_CHECKING:
    from urctl.control.loop import Observer

__all__ = [
    "chain_observers",
    "hold_kept_viewers",
    "maybe_video",
    "release_run_viewer",
    "start_run_viewer",
    "viewer_observer",
]

#: A simulated run paced to the wall clock sleeps only when it is this far ahead (s).
PACE_AHEAD_S = 0.03

_KEEP_IDS: set[int] = set()
_KEPT: list[Any] = []


def start_run_viewer(opts: RunOptions, model: URModel, T_tool0_tcp: Any = None) -> Any:
    """The live viewer of a run when ``--viewer`` or ``--keep-viewer`` asks for it, else None.

    Checks the port first (exit 2 with ``port P is in use; pass --port N``), opens a browser
    unless ``--no-browser``, and prints the address on stderr.
    """
    if not opts.wants_viewer:
        return None
    from urctl.viewer import Look, Viewer, check_port_free

    port = int(opts.viewer_port)
    if not (1 <= port <= 65535):
        raise InvalidInputError(f"--viewer-port must be 1-65535, got {port}")
    check_port_free("127.0.0.1", port)
    viewer = Viewer(
        model, port=port, T_tool0_tcp=T_tool0_tcp, look=Look(open_browser=not opts.no_browser)
    )
    if opts.keep_viewer:
        _KEEP_IDS.add(id(viewer))
    after = "kept up after the run until Ctrl-C" if opts.keep_viewer else "closes when the run ends"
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

    Returns at once when there are none.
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


def chain_observers(*observers: Observer | None) -> Observer:
    """One control-loop observer calling each non-None observer in turn."""
    obs = [o for o in observers if o is not None]

    def observer(t: float, q: Any, q_cmd: Any, pe: float, re: float) -> None:
        for o in obs:
            o(t, q, q_cmd, pe, re)

    return observer


def viewer_observer(viewer: Any, real_time: bool = True) -> Observer | None:
    """Observer feeding the viewer; with ``real_time`` the run is paced to the wall clock
    (simulated runs go faster than real time and would be over before the browser shows
    them). The robot backend paces itself, so this only ever waits on simulated ones."""
    if viewer is None:
        return None
    start: list[float] = []

    def observer(t: float, q: Any, q_cmd: Any, pe: float, re: float) -> None:
        viewer.update(q, t)
        if not real_time:
            return
        now = time.perf_counter()
        if not start:
            start.extend([now, t])
            return
        ahead = (t - start[1]) - (now - start[0])
        if ahead > PACE_AHEAD_S:
            time.sleep(ahead)

    return observer


@contextlib.contextmanager
def maybe_video(
    robot: Any, path: str | None, camera: str | Framing = "overview"
) -> Iterator[str | None]:
    """Record the run to ``path`` when given and the backend can render, from a camera that
    frames a :class:`Framing` (:mod:`urctl.backends.framing`) or a camera of the scene by
    name."""
    if path is None:
        yield None
        return
    if not isinstance(robot, SupportsVideo):
        raise InvalidInputError("--video needs the sim backend (--backend sim)")
    robot.start_video(path, Video(camera=camera))
    try:
        yield path
    finally:
        robot.stop_video()
