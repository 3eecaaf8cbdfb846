"""``urctl view``: serve the viewer until Ctrl-C (the CLI calls :func:`run_view`)."""

from __future__ import annotations

import sys
from typing import Any

from urctl.models import model as get_model

__all__ = ["run_view"]


def run_view(
    model_name: str | None = "ur5",
    port: int = 8080,
    no_browser: bool = False,
    run_dir: str | None = None,
    host: str = "127.0.0.1",
    scene: Any = None,
    camera: str | None = None,
) -> int:
    """Serve the 3D viewer for ``model_name`` on ``host:port`` until Ctrl-C; returns 130
    then (the exit code of an interrupted command), 0 when the viewer closed by itself.

    With ``run_dir``, replays that run's ``log.jsonl`` with a time slider instead; then
    ``model_name=None`` takes the model the run's log names (else UR5), and ``camera`` (a
    view name) frames the whole run (:func:`~urctl.viewer._replay.frame_replay`).
    Raises :class:`~urctl.errors.UrctlError` subclasses for bad input: an unknown model,
    a port in use (``"port 8080 is in use; pass --port N"``), a missing or empty log, or
    viser not installed.
    """
    from urctl.viewer._replay import read_run_log, replay
    from urctl.viewer._viewer import Look, Viewer, check_port_free

    check_port_free(host, port)
    log_model = None
    if run_dir is not None:
        log_model = read_run_log(run_dir).model_name  # fail fast, before the server starts
    m = get_model(model_name or log_model or "ur5")
    viewer = None
    try:
        if run_dir is not None:
            print(
                f"urctl viewer: replaying {run_dir} at http://{host}:{port} (Ctrl-C to stop)",
                file=sys.stderr,
                flush=True,
            )
            replay(
                run_dir,
                port,
                model=m,
                host=host,
                open_browser=not no_browser,
                block=True,
                camera=camera,
            )
            return 0
        viewer = Viewer(m, port=port, host=host, look=Look(open_browser=not no_browser))
        viewer.on_move = _sim_move_callback(viewer, m, scene)
        if scene is not None:
            viewer.show_obstacles(scene)
        print(
            f"urctl viewer: {m.name} at {viewer.url} (Ctrl-C to stop)", file=sys.stderr, flush=True
        )
        viewer.wait_closed()
    except KeyboardInterrupt:  # Ctrl-C, also while the server is still starting
        return INTERRUPTED
    finally:
        if viewer is not None:
            viewer.close()
    return 0


#: Exit code of ``urctl view`` stopped by Ctrl-C (as every urctl command's).
INTERRUPTED = 130


def _sim_move_callback(viewer: Any, m: Any, scene: Any = None) -> Any:
    """The "Move" button: run the chosen scheme from the shown configuration to the goal on
    the simulation backend (the kinematic one without ``urctl[sim]``), live at real time."""
    import importlib.util
    import time

    def on_move(method: str, T_base_goal: Any) -> None:
        from urctl.backends import make_backend
        from urctl.control import Controller, ControllerConfig
        from urctl.errors import UrctlError

        backend = "sim" if importlib.util.find_spec("mujoco") is not None else "kinematic"
        robot = make_backend(backend, m, q0=viewer.q)
        if scene is not None and scene.obstacles and hasattr(robot, "add_obstacles"):
            robot.add_obstacles(scene.obstacles)
        start: list[float] = []

        def observer(t: float, q: Any, q_cmd: Any, pe: float, re: float) -> None:
            viewer.update(q, t)
            now = time.perf_counter()
            if not start:
                start.extend([now, t])
            elif (t - start[1]) - (now - start[0]) > 0.03:
                time.sleep((t - start[1]) - (now - start[0]))

        try:
            ctl = Controller(robot, method, config=ControllerConfig(observer=observer, scene=scene))
            res = ctl.move_to(T_base_goal)
            viewer.set_status(
                f"{method} on {backend}: {'converged' if res.converged else 'not converged'}, "
                f"{res.position_error_m * 1000:.3f} mm in {res.duration_s:.2f} s"
            )
        except UrctlError as exc:
            viewer.set_status(f"{method}: {exc}")
        finally:
            robot.close()

    return on_move
