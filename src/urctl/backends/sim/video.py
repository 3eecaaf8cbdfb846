"""Offscreen rendering of the simulation to MP4 (imageio + ffmpeg) and PNG.

Rendering uses ``MUJOCO_GL`` (``egl`` by default, set in :mod:`urctl.backends.sim._mj`);
on a machine without a GPU, EGL runs on Mesa's software rasteriser, so a 640x480 frame
costs milliseconds (see ``benchmarks/sim.py``). Frames are rendered at video rate (one per
``1 / fps`` s of robot time), never per physics step.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from urctl.backends.sim._mj import mujoco
from urctl.errors import BackendError, InvalidInputError, OptionalDependencyError

__all__ = ["VideoRecorder", "render_frame", "write_png"]

_MAX_W, _MAX_H = 1920, 1080  # the scene's offscreen buffer (visual/global offwidth/height)


def _imageio() -> Any:
    try:
        import imageio.v2 as imageio
    except ImportError:
        raise OptionalDependencyError("video output", "sim", "imageio") from None
    return imageio


def _check_size(width: int, height: int) -> None:
    if not (16 <= int(width) <= _MAX_W and 16 <= int(height) <= _MAX_H):
        raise InvalidInputError(
            f"video size {width}x{height} must be within 16x16 and {_MAX_W}x{_MAX_H} pixels"
        )


def _use_egl_if_headless() -> bool:
    """Switch MuJoCo's offscreen context to EGL when MuJoCo was imported (by other code)
    before ``MUJOCO_GL`` was set, picked GLFW, and there is no display. True if switched."""
    import os

    try:
        from mujoco.rendering.classic import gl_context
    except ImportError:  # pragma: no cover - layout of other MuJoCo versions
        return False
    chosen = str(getattr(gl_context, "_MUJOCO_GL", "egl"))
    default_choice = ("", "glfw", "enable", "enabled", "on", "true", "1")
    if chosen not in default_choice or os.environ.get("DISPLAY"):
        return False
    try:
        from mujoco.egl import GLContext
    except Exception:
        return False
    gl_context.GLContext = GLContext
    gl_context._MUJOCO_GL = "egl"
    return True


def _renderer(model: Any, width: int, height: int) -> Any:
    # before the first attempt: a failed GLFW context leaves MuJoCo unable to render at all
    _use_egl_if_headless()
    try:
        return mujoco.Renderer(model, height=int(height), width=int(width))
    except Exception as exc:
        raise BackendError(
            f"offscreen rendering failed ({exc}); set MUJOCO_GL=egl (or osmesa) and check "
            "that the EGL/Mesa libraries are installed"
        ) from exc


def _camera_id(model: Any, camera: str) -> int:
    try:
        return int(model.camera(camera).id)
    except KeyError:
        names = [model.camera(i).name for i in range(model.ncam)]
        raise InvalidInputError(f"unknown camera {camera!r}; choose one of {names}") from None


_INK_RGBA = np.array([0.05, 0.1, 0.45, 1.0], dtype=np.float32)
#: Ink lines are drawn as GL lines (width in pixels): capsules cost ~0.7 ms each per frame
#: in software rendering, lines a few microseconds.
_INK_WIDTH_PX = 2.5


def _add_ink(scene: Any, segments: list[tuple[Any, Any]] | None) -> None:
    """Append the pen's ink strokes (world-frame segments) to a ``MjvScene`` as lines."""
    if not segments:
        return
    eye3 = np.eye(3).ravel()
    zero = np.zeros(3)
    for a, b in segments:
        if scene.ngeom >= scene.maxgeom:
            break
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_LINE, zero, zero, eye3, _INK_RGBA)
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, _INK_WIDTH_PX, a, b)
        scene.ngeom += 1


def render_frame(
    model: Any,
    data: Any,
    width: int,
    height: int,
    camera: str,
    ink: list[tuple[Any, Any]] | None = None,
) -> NDArray[np.uint8]:
    """One RGB frame ``(height, width, 3)`` of ``data`` from the scene camera ``camera``,
    with optional ink segments (pairs of world points, m) drawn on top."""
    _check_size(width, height)
    cam = _camera_id(model, camera)
    r = _renderer(model, width, height)
    try:
        r.update_scene(data, camera=cam)
        _add_ink(r.scene, ink)
        return r.render().copy()
    finally:
        r.close()


def write_png(path: Path, image: NDArray[np.uint8]) -> Path:
    """Write an RGB image to ``path`` (PNG); returns the path."""
    path.parent.mkdir(parents=True, exist_ok=True)
    _imageio().imwrite(path, image, format="png")
    return path


class VideoRecorder:
    """Writes frames of a running simulation to an H.264 MP4 at a fixed video rate.

    Args:
        model: the compiled ``mujoco.MjModel``.
        path: output file (``.mp4``).
        fps: frames per second of robot time (1-120).
        width, height: pixels; rounded up to a multiple of 16 for the encoder.
        camera: scene camera name.
    """

    def __init__(self, model: Any, path: Path, fps: float, width: int, height: int, camera: str):
        if not (1.0 <= float(fps) <= 120.0):
            raise InvalidInputError(f"fps must be 1-120, got {fps}")
        width = int(-(-int(width) // 16) * 16)
        height = int(-(-int(height) // 16) * 16)
        _check_size(width, height)
        self.path = Path(path)
        self.fps = float(fps)
        self.width, self.height = width, height
        self.camera = camera
        self.frames = 0
        self.next_time = 0.0
        self.render_seconds = 0.0
        self._cam = _camera_id(model, camera)
        self._renderer = _renderer(model, width, height)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._writer = _imageio().get_writer(
                str(self.path),
                fps=self.fps,
                codec="libx264",
                quality=7,
                pixelformat="yuv420p",
                macro_block_size=16,
                ffmpeg_log_level="error",
            )
        except Exception as exc:
            self._renderer.close()
            raise OptionalDependencyError("MP4 video", "sim", "imageio-ffmpeg") from exc

    def rebind(self, model: Any) -> None:
        """Continue with a recompiled model (after objects or a tool were added)."""
        self._renderer.close()
        self._cam = _camera_id(model, self.camera)
        self._renderer = _renderer(model, self.width, self.height)

    def capture(self, data: Any, t: float, ink: list[tuple[Any, Any]] | None = None) -> None:
        """Render the state ``data`` at robot time ``t`` (s) and append it as a frame."""
        import time

        t0 = time.perf_counter()
        self._renderer.update_scene(data, camera=self._cam)
        _add_ink(self._renderer.scene, ink)
        self._writer.append_data(self._renderer.render())
        self.render_seconds += time.perf_counter() - t0
        self.frames += 1
        if self.frames == 1:
            self.next_time = t + 1.0 / self.fps - 1e-9
        else:
            self.next_time += 1.0 / self.fps

    def close(self) -> Path:
        """Finish the file; returns its path."""
        self._writer.close()
        self._renderer.close()
        return self.path
