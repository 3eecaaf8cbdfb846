"""Headless-Chromium screenshots of a running viewer (playwright driving Debian's chromium).

No browser is downloaded: playwright (PyPI, the ``dev`` extra) drives the system Chromium
at :data:`CHROMIUM` (``scripts/install_browser.sh`` installs it), rendering WebGL in
software (SwiftShader).

Command line::

    python -m urctl.viewer.screenshot http://127.0.0.1:8080 shot.png   # a running viewer
    python -m urctl.viewer.screenshot --demo docs/viewer.png            # the README picture
"""

from __future__ import annotations

import argparse
import itertools
import shutil
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from urctl.errors import OptionalDependencyError, UrctlError

__all__ = [
    "CHROMIUM",
    "CHROMIUM_ARGS",
    "HIDE_NOTIFICATIONS_CSS",
    "chromium_available",
    "launch_browser",
    "open_viewer_page",
    "screenshot",
]

#: The Debian package's browser binary.
CHROMIUM = "/usr/bin/chromium"
#: Launch flags: headless, no sandbox (root in containers), no network chatter, software GL.
CHROMIUM_ARGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
    "--use-angle=swiftshader",
    "--use-gl=angle",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
)
#: CSS that hides viser's toasts (e.g. "Software WebGL rendering detected").
HIDE_NOTIFICATIONS_CSS = ".mantine-Notifications-root { display: none !important; }"
#: Text the viewer's GUI panel shows once the scene has arrived (see Viewer._build_gui).
_READY_TEXT = "text=urctl ·"


def chromium_available() -> bool:
    """True if the system Chromium exists."""
    return Path(CHROMIUM).is_file() or shutil.which("chromium") is not None


@contextmanager
def launch_browser() -> Iterator[Any]:
    """A headless Chromium (playwright ``Browser``), fresh temporary profile; closed on exit."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        raise OptionalDependencyError("browser screenshots", "dev", "playwright") from None
    exe = CHROMIUM if Path(CHROMIUM).is_file() else shutil.which("chromium")
    if exe is None:
        raise UrctlError(f"{CHROMIUM} not found; run scripts/install_browser.sh")
    # playwright's launch() gives every browser a fresh temporary profile (it refuses an
    # explicit --user-data-dir), so nothing persists between runs.
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, headless=True, args=list(CHROMIUM_ARGS))
        try:
            yield browser
        finally:
            browser.close()


def open_viewer_page(
    browser: Any,
    url: str,
    width: int = 1280,
    height: int = 720,
    timeout_s: float = 20.0,
    wait_drawn: bool = True,
) -> Any:
    """Open ``url`` in a new page and wait until the viewer's scene is drawn; returns the page.

    "Drawn" means: the GUI panel shows the viewer's status line (so the scene messages,
    sent before it, have arrived) and, with ``wait_drawn``, two screenshots 0.3 s apart
    are identical.
    """
    page = browser.new_page(viewport={"width": width, "height": height})
    page.goto(url, wait_until="domcontentloaded", timeout=timeout_s * 1000)
    page.add_style_tag(content=HIDE_NOTIFICATIONS_CSS)
    page.wait_for_selector("canvas", timeout=timeout_s * 1000)
    page.wait_for_selector(_READY_TEXT, timeout=timeout_s * 1000)
    if wait_drawn:
        wait_until_stable(page, timeout_s=timeout_s)
    return page


def wait_until_stable(page: Any, timeout_s: float = 10.0, interval_s: float = 0.3) -> bytes:
    """Screenshot ``page`` until two consecutive PNGs match; returns the last one."""
    deadline = time.monotonic() + timeout_s
    last = page.screenshot()
    while time.monotonic() < deadline:
        time.sleep(interval_s)
        img = page.screenshot()
        if img == last:
            return img
        last = img
    return last


def screenshot(
    url: str, path: str | Path, width: int = 1280, height: int = 720, timeout_s: float = 20.0
) -> Path:
    """Save a PNG of the viewer at ``url`` (already serving) to ``path``; returns the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    with launch_browser() as browser:
        page = open_viewer_page(browser, url, width, height, timeout_s)
        out.write_bytes(wait_until_stable(page))
    return out


def demo_scene(viewer: Any) -> None:
    """Fill ``viewer`` (a UR5) with the README's scene: a pose, a square path on the table
    with its waypoint frames, half of it traced by the pen, and a goal frame."""
    import numpy as np

    viewer.update([0.35, -1.75, 1.9, -1.75, -1.57, 0.0], t=2.48)
    corner = np.array([-0.45, -0.25, 0.002])  # metres, in base
    square = np.array([[0, 0], [0.2, 0], [0.2, 0.2], [0, 0.2], [0, 0]])
    path = np.array(
        [
            corner + np.r_[a + (b - a) * s, 0.0]
            for a, b in itertools.pairwise(square)
            for s in np.linspace(0, 1, 20)
        ]
    )
    viewer.show_path(path)
    viewer.add_trace_points(path[:50], new_stroke=True)
    down = np.diag([1.0, -1.0, -1.0])  # tool z pointing down at the table
    waypoints = []
    for p in path[::20]:
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = down, p + np.array([0.0, 0.0, 0.05])  # 5 cm above the paper
        waypoints.append(T)
    viewer.show_waypoints(waypoints)
    T_goal = np.eye(4)
    T_goal[:3, :3], T_goal[:3, 3] = down, [-0.15, 0.5, 0.3]
    viewer.set_goal(T_goal)


def _main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("url", nargs="?", help="a running viewer's address")
    ap.add_argument("path", help="where to write the PNG")
    ap.add_argument("--demo", action="store_true", help="start a UR5 viewer with the README scene")
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=720)
    args = ap.parse_args(argv)
    if args.demo:
        import socket
        import time

        from urctl.backends.base import PEN
        from urctl.models import model
        from urctl.viewer import Viewer

        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        with Viewer(model("ur5"), port=port, T_tool0_tcp=PEN.T_tool0_tcp) as viewer:
            demo_scene(viewer)
            time.sleep(0.5)  # let the display thread push the scene
            # full quality (shadows, environment map) takes ~20-40 s in software WebGL
            print(screenshot(viewer.url, args.path, args.width, args.height, timeout_s=120))
        return 0
    if args.url is None:
        ap.error("give a viewer URL, or --demo")
    print(screenshot(args.url, args.path, args.width, args.height))
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
