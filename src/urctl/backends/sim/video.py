"""Offscreen rendering of the simulation to MP4 (imageio + ffmpeg) and PNG.

Rendering uses ``MUJOCO_GL`` (``egl`` by default, set in :mod:`urctl.backends.sim._mj`);
on a machine without a GPU, EGL runs on Mesa's software rasteriser, so a 640x480 frame
costs milliseconds (see ``benchmarks/sim.py``). Frames are rendered at video rate (one per
``1 / fps`` s of robot time), never per physics step.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from urctl.backends.base import Framing, Video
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
    _add_lines(scene, segments or (), _INK_RGBA, _INK_WIDTH_PX)


_PLAN_RGBA = np.array([1.0, 0.55, 0.0, 0.9], dtype=np.float32)
_TRAIL_RGBA = np.array([0.1, 0.6, 0.95, 1.0], dtype=np.float32)
_AXIS_RGBA = (
    np.array([0.9, 0.1, 0.1, 1.0], dtype=np.float32),
    np.array([0.1, 0.75, 0.1, 1.0], dtype=np.float32),
    np.array([0.1, 0.2, 0.95, 1.0], dtype=np.float32),
)
_AXIS_LENGTH_M = 0.06  # goal frames' axes drawn into the video
_PLAN_SEGMENTS = 3000  # at most this many plan segments per frame (the scene holds 10000 geoms)


def _add_lines(scene: Any, segments: Any, rgba: Any, width_px: float) -> None:
    """Append world-frame segments (pairs of points, m) to a ``MjvScene`` as GL lines."""
    eye3 = np.eye(3).ravel()
    zero = np.zeros(3)
    for a, b in segments:
        if scene.ngeom >= scene.maxgeom:
            break
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_LINE, zero, zero, eye3, rgba)
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, width_px, a, b)
        scene.ngeom += 1


def plan_segments(paths_world: list[Any], limit: int = _PLAN_SEGMENTS) -> list[tuple[Any, Any]]:
    """Segments of the planned polylines (world, m), thinned to at most ``limit``."""
    segs = [(p[i], p[i + 1]) for p in paths_world for i in range(len(p) - 1)]
    step = max(1, -(-len(segs) // limit))
    return segs[::step]


def goal_segments(goals_world: list[Any]) -> list[list[tuple[Any, Any]]]:
    """The x, y and z axes of each goal frame (world 4x4) as segments, one list per axis."""
    return [
        [(T[:3, 3], T[:3, 3] + _AXIS_LENGTH_M * T[:3, k]) for T in goals_world] for k in range(3)
    ]


def _arm_ids(model: Any) -> tuple[list[int], list[int], int]:
    """The arm's bodies (base to tool, the ``base`` frame body left out), the cubes' bodies
    and the TCP site of a compiled scene."""
    root = model.body_rootid[model.site_bodyid[model.site("base").id]]
    names = [model.body(i).name for i in range(model.nbody)]
    arm = [i for i in range(1, model.nbody) if model.body_rootid[i] == root and names[i] != "base"]
    cubes = [i for i in range(model.nbody) if names[i].startswith("cube/")]
    return arm, cubes, int(model.site("tcp").id)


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
        camera: scene camera name, or a :class:`~urctl.backends.base.Framing`: a free camera
            that frames the work in ``scene`` (the :class:`~.scene.SimScene`: its cubes,
            papers and obstacles), see :mod:`urctl.backends.framing`.
        scene: the simulation's scene (for a framing).
    """

    def __init__(self, model: Any, path: Path, video: Video, scene: Any = None):
        fps, width, height, camera = video.fps, video.width, video.height, video.camera
        if not (1.0 <= float(fps) <= 120.0):
            raise InvalidInputError(f"fps must be 1-120, got {fps}")
        width = int(-(-int(width) // 16) * 16)
        height = int(-(-int(height) // 16) * 16)
        _check_size(width, height)
        self.path = Path(path)
        self.fps = float(fps)
        self.width, self.height = width, height
        self.camera = camera
        #: the :class:`~urctl.backends.framing.Framer` of the free camera (made at the
        #: first frame, when the arm's pose is known), or None
        self.framer: Any = None
        self._framing = camera if isinstance(camera, Framing) else None
        self._scene = scene
        self._free: Any = None
        if self._framing is not None:
            self._free = mujoco.MjvCamera()
            self._free.type = mujoco.mjtCamera.mjCAMERA_FREE
            self._ids = _arm_ids(model)
        self._model_fovy = float(model.vis.global_.fovy)
        self._plan: list[Any] = []
        self._goals: list[list[Any]] = [[], [], []]
        self._trail: list[Any] = []
        #: per frame: robot time, the free camera and its world pose, the TCP (world)
        self.track: list[dict[str, Any]] = []
        self.frames = 0
        self.next_time = 0.0
        self.render_seconds = 0.0
        self._cam = _camera_id(model, camera) if isinstance(camera, str) else -1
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
        if isinstance(self.camera, str):
            self._cam = _camera_id(model, self.camera)
        else:
            self._ids = _arm_ids(model)
        self._renderer = _renderer(model, self.width, self.height)

    def capture(self, data: Any, t: float, ink: list[tuple[Any, Any]] | None = None) -> None:
        """Render the state ``data`` at robot time ``t`` (s) and append it as a frame (with
        a framing: the arm kept in the picture, the TCP's trail drawn)."""
        import time

        t0 = time.perf_counter()
        if self._framing is None:
            self._renderer.update_scene(data, camera=self._cam)
        else:
            self._update_free(data, t)
        scene = self._renderer.scene
        _add_lines(scene, self._plan, _PLAN_RGBA, 1.5)
        for segs, rgba in zip(self._goals, _AXIS_RGBA, strict=True):
            _add_lines(scene, segs, rgba, 3.0)
        _add_lines(scene, itertools.pairwise(self._trail), _TRAIL_RGBA, 2.0)
        _add_ink(scene, ink)
        self._writer.append_data(self._renderer.render())
        self.render_seconds += time.perf_counter() - t0
        self.frames += 1
        if self.frames == 1:
            self.next_time = t + 1.0 / self.fps - 1e-9
        else:
            self.next_time += 1.0 / self.fps

    def _update_free(self, data: Any, t: float) -> None:
        arm_ids, cube_ids, tcp_site = self._ids
        tcp = np.array(data.site_xpos[tcp_site], dtype=float)
        arm = np.vstack([data.xpos[arm_ids], tcp])
        if self.framer is None and self._framing is not None:
            from urctl.backends.framing import scene_framer

            sc = self._scene
            objects = (sc.cubes, sc.papers, sc.obstacles)
            lens = (self._model_fovy, self.width / self.height)
            self.framer, (paths, goals) = scene_framer(
                self._framing, sc.model, sc.T_world_base, objects, arm, lens
            )
            self._plan, self._goals = plan_segments(paths), goal_segments(goals)
        pose = self.framer.update(np.vstack([arm, data.xpos[cube_ids]]))
        cam = self._free
        cam.lookat[:] = pose.lookat
        cam.distance, cam.azimuth, cam.elevation = pose.distance, pose.azimuth, pose.elevation
        self._renderer.update_scene(data, camera=cam)
        # the scene's two cameras are the eyes of a stereo pair (``vis.global_.ipd`` apart);
        # the mono picture is taken from their middle
        eyes = self._renderer.scene.camera
        pos = 0.5 * (np.asarray(eyes[0].pos) + np.asarray(eyes[1].pos))
        gl = eyes[0]
        self._trail.append(tcp)
        self.track.append(
            {
                "t": round(float(t), 4),
                **pose.to_dict(),
                "pos": [float(v) for v in pos],
                "forward": [float(v) for v in gl.forward],
                "up": [float(v) for v in gl.up],
                "tcp": [float(v) for v in tcp],
            }
        )

    def close(self) -> Path:
        """Finish the file (and, with a framer, its camera track ``<name>.camera.json``:
        the free camera of every frame, see :mod:`urctl.backends.framing`); returns
        the video's path."""
        self._writer.close()
        self._renderer.close()
        if self.framer is not None:
            import json

            track = {
                "fovy_deg": self.framer.fovy,
                "width": self.width,
                "height": self.height,
                "azimuth": self.framer.azimuth,
                "elevation": self.framer.elevation,
                "widened": self.framer.refits,
                "frames": self.track,
            }
            self.camera_track_path().write_text(json.dumps(track), encoding="utf-8")
        return self.path

    def camera_track_path(self) -> Path:
        """Where :meth:`close` writes the camera track: ``video.mp4`` -> ``video.camera.json``."""
        return self.path.with_suffix(".camera.json")
