"""How a run runs: :class:`RunOptions`, read once from the command line and checked once.

Every default of a run lives here or in the layer that owns the quantity: the speed
fraction's (:data:`~urctl.control.params.DEFAULT_SPEED_FRACTION` on the simulated backends,
:data:`ROBOT_SPEED_FRACTION` on the real robot), the viewer's port, the backend's.
"""

from __future__ import annotations

import dataclasses
import importlib.util
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from urctl.backends import BACKEND_NAMES
from urctl.backends.base import VIEWS
from urctl.control.params import DEFAULT_SPEED_FRACTION, check_speed_fraction
from urctl.errors import InvalidInputError, OptionalDependencyError

__all__ = [
    "DEFAULT_VIEWER_PORT",
    "ROBOT_SPEED_FRACTION",
    "RunOptions",
    "RunOptionsFor",
    "check_choice",
    "default_backend",
    "speed_fraction_for",
]

#: The speed fraction on the real robot when ``--speed`` is not given (the simulated
#: backends use :data:`~urctl.control.params.DEFAULT_SPEED_FRACTION`).
ROBOT_SPEED_FRACTION = 0.25
#: The live viewer's HTTP port on 127.0.0.1.
DEFAULT_VIEWER_PORT = 8080


#: The command line's run options, given the backend and the speed fraction that a task file
#: (or a run folder) sets, None where it sets none; what the command line gives wins. The run
#: layer calls it once it has read the file, so the options are checked after the file is.
RunOptionsFor = Callable[[str | None, float | None], "RunOptions"]


def default_backend() -> str:
    """``sim`` when MuJoCo is installed, else ``kinematic``."""
    return "sim" if importlib.util.find_spec("mujoco") is not None else "kinematic"


def check_choice(value: str, choices: tuple[str, ...], what: str) -> str:
    """``value`` when it is one of ``choices``; else :class:`InvalidInputError` naming them."""
    if value not in choices:
        raise InvalidInputError(f"unknown {what} {value!r}; choose one of: {', '.join(choices)}")
    return value


def speed_fraction_for(backend: str | None, speed: float | None) -> float:
    """``speed`` (checked), else the default of ``backend``: :data:`ROBOT_SPEED_FRACTION` on
    the real robot, :data:`~urctl.control.params.DEFAULT_SPEED_FRACTION` elsewhere."""
    if speed is not None:
        return check_speed_fraction(speed, "--speed: speed fraction")
    return ROBOT_SPEED_FRACTION if backend == "rtde" else DEFAULT_SPEED_FRACTION


@dataclass(frozen=True)
class RunOptions:
    """How a run command runs (backend, speed, preview, viewer, video, faults, dry run).

    Checked once, when made (bad input: :class:`~urctl.errors.InvalidInputError` before any
    run folder exists). ``backend`` is resolved (never None). ``speed`` is the fraction
    given (None: the backend's default, see :attr:`speed_fraction`).

    Attributes:
        backend: ``sim``, ``kinematic`` or ``rtde``.
        host: the robot's address (``rtde`` only, required there).
        speed: fraction of the joint speed limits, in (0, 1], or None.
        preview: run the plan on the simulator first (None: on for ``rtde``).
        yes: run after a clean preview without asking.
        ask: asks a person the preview's question (None: nobody can answer; needs ``yes``).
        gripper_output: the standard digital output that closes the gripper (``rtde``).
        video: MP4 path ("" for ``video.mp4`` in the run folder; ``sim`` only), or None.
        camera: the video's camera (:data:`~urctl.backends.base.VIEWS`; ``auto`` frames the
            work, :mod:`urctl.backends.framing`), ``overview`` (the simulation's fixed
            camera) or the name of one of the ``scene_file``'s cameras.
        scene_file: the ``--scene`` file, whose ``[[cameras]]`` the camera may name (read
            only for a named camera), or None.
        inject: a fault to inject (``KIND@T``, simulated backends only), or None.
        viewer / viewer_port / no_browser / keep_viewer: the live browser viewer.
        json: the caller prints JSON only (no progress bars).
        out: the run folder asked for (None: a fresh ``runs/<kind>-<time>``).
        dry_run: run every check on the kinematic backend (:meth:`for_dry_run`).
        plots: write the run's plots (pick-place: ``errors.png``, ``joints.png``): None after
            a successful run only (a failed run writes its report and log), True always
            (``--plots``), False never (``--no-plots``).
        dry_run_for: with ``dry_run`` applied: the backend the real run would use.
    """

    backend: str = dataclasses.field(default_factory=default_backend)
    host: str | None = None
    speed: float | None = None
    preview: bool | None = None
    yes: bool = False
    ask: Callable[[str], str] | None = None
    gripper_output: int | None = None
    video: str | None = None
    camera: str = "auto"
    scene_file: str | None = None
    inject: str | None = None
    viewer: bool = False
    viewer_port: int = DEFAULT_VIEWER_PORT
    no_browser: bool = False
    keep_viewer: bool = False
    json: bool = False
    out: str | None = None
    dry_run: bool = False
    plots: bool | None = None
    dry_run_for: str | None = None

    def __post_init__(self) -> None:
        name = check_choice(self.backend, BACKEND_NAMES, "backend")
        if self.inject and name == "rtde":
            raise InvalidInputError(
                "--inject works with the simulated backends only (sim, kinematic)"
            )
        if self.inject:
            from urctl.backends.faults import parse_inject

            parse_inject(self.inject)
        if name == "rtde" and not self.host:
            raise InvalidInputError("--backend rtde needs --host IP (the robot's address)")
        named_cameras = () if self.camera in (*VIEWS, "overview") else self.scene_cameras
        if self.camera not in (*VIEWS, "overview", *named_cameras):
            named = ", ".join(named_cameras) or "none in the scene file"
            raise InvalidInputError(
                f"unknown camera {self.camera!r}; choose {', '.join(VIEWS)}, overview (the "
                f"simulation's fixed camera) or a [[cameras]] name of the --scene file ({named})"
            )
        if self.video is not None and name != "sim":
            raise InvalidInputError(f"--video needs the sim backend (--backend sim), not {name}")
        if name == "sim" and importlib.util.find_spec("mujoco") is None:
            raise OptionalDependencyError("the simulation backend", "sim", "mujoco")
        speed_fraction_for(name, self.speed)
        if self.wants_viewer and not (0 < int(self.viewer_port) < 65536):
            raise InvalidInputError(f"--viewer-port must be in 1-65535, got {self.viewer_port}")

    @property
    def scene_cameras(self) -> tuple[str, ...]:
        """The names of the ``scene_file``'s cameras (``[[cameras]]``; none without one)."""
        if not self.scene_file:
            return ()
        from urctl.tasks.scenefile import load_scene_file

        return tuple(c.name for c in load_scene_file(self.scene_file).cameras)

    @property
    def speed_fraction(self) -> float:
        """``speed``, else :data:`ROBOT_SPEED_FRACTION` on the real robot and
        :data:`~urctl.control.params.DEFAULT_SPEED_FRACTION` on the simulated backends."""
        return speed_fraction_for(self.backend, self.speed)

    @property
    def wants_viewer(self) -> bool:
        """``--viewer`` or ``--keep-viewer``."""
        return bool(self.viewer or self.keep_viewer)

    @property
    def wants_preview(self) -> bool:
        """The simulator preview runs first: on the real robot unless ``--no-preview``."""
        return self.backend == "rtde" and self.preview is not False

    def for_dry_run(self) -> RunOptions:
        """With ``dry_run``: the same run on the kinematic backend (``self`` otherwise). The
        chosen backend's speed fraction is kept; the video, the viewer and the preview are
        dropped (the kinematic backend has none); ``dry_run_for`` names the backend the real
        run would use."""
        if not self.dry_run or self.dry_run_for is not None:
            return self
        return dataclasses.replace(
            self,
            backend="kinematic",
            dry_run_for=self.backend,
            speed=self.speed_fraction,
            video=None,
            viewer=False,
            keep_viewer=False,
            preview=False,
            host=None,
        )

    def video_path(self, out: Path) -> str | None:
        """Where the video goes: ``video`` or ``video.mp4`` in the run folder ``out``."""
        if self.video is None:
            return None
        return self.video or str(out / "video.mp4")
