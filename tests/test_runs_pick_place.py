"""``urctl.runs.pick_place.run``: one call from the command line's plain values (and a task
file) to a pick-and-place run or a program."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from urctl.errors import InvalidInputError, TaskFileError
from urctl.export.deliver import ProgramTarget
from urctl.runs.options import RunOptions
from urctl.runs.pick_place import PickPlaceRequest, run

#: The pick and the place in front of the UR5, tool pointing down (base, m and rad): the
#: frames of tests/test_cli_pick_place.py.
START = np.array([-0.45, 0.25, 0.02, 3.14159, 0.0, 0.0])
TARGET = np.array([-0.40, -0.30, 0.02, 3.14159, 0.0, 0.0])


def _kinematic(out: Path, given: list[tuple[str | None, float | None]]) -> Any:
    """Run options on the kinematic backend in ``out``; records what the run layer passed."""

    def options_for(backend: str | None, speed: float | None) -> RunOptions:
        given.append((backend, speed))
        return RunOptions(backend=backend or "kinematic", speed=speed, out=str(out), json=True)

    return options_for


def _request(how: Any, **changes: Any) -> PickPlaceRequest:
    return dataclasses.replace(PickPlaceRequest(how=how, start=START, target=TARGET), **changes)


def test_a_request_runs_the_task_and_reports_it(tmp_path: Path) -> None:
    out, given = tmp_path / "run", []
    report, failure = run(_request(_kinematic(out, given), tool="none"))
    assert failure is None
    assert given == [(None, None)]  # no task file: nothing for the options to take
    assert report["success"] is True
    names = [w["name"] for w in report["waypoints"]]
    assert names[0] == "home" and names.index("grip") < names.index("release")
    # every waypoint stopped at (a blended one is only passed) to the run layer's tolerance
    # (runs.pick_place.TOL_P_M, 0.1 mm)
    reached = [w for w in report["waypoints"] if not w.get("pass_through")]
    assert reached and all(w["position_error_m"] < 1e-4 for w in reached)
    # the run ends above the place: the default approach height (0.15 m) over its z
    assert report["final_tcp_pose"][:3] == pytest.approx([-0.40, -0.30, 0.17], abs=1e-4)
    assert report["tol_p"] == 1e-4 and report["speed_fraction"] == 0.5
    assert json.loads((out / "report.json").read_text())["success"] is True


def test_the_task_file_fills_what_the_command_line_leaves_out(tmp_path: Path) -> None:
    task = tmp_path / "job.toml"
    task.write_text(
        "start = [-0.45, 0.25, 0.02, 3.14159, 0, 0]\n"
        "target = [-0.40, -0.30, 0.02, 3.14159, 0, 0]\n"
        'method = "rr"\nbackend = "kinematic"\nspeed = 0.3\nmargins = [12, 11, 6]\n'
    )
    out, given = tmp_path / "run", []
    report, failure = run(
        PickPlaceRequest(how=_kinematic(out, given), task=str(task), method="dls", z_offset=0.1)
    )
    assert failure is None
    assert given == [("kinematic", 0.3)]  # the file's backend and speed reach the options
    assert report["method"] == "dls"  # the command line's method wins over the file's rr
    assert report["speed_fraction"] == 0.3
    assert report["margins"]["table_mm"] == 12.0 and report["margins"]["self_mm"] == 6.0
    assert report["approach_m"] == {"pick": 0.1, "place": 0.1}  # the command line's z offset


@pytest.mark.parametrize(
    ("changes", "error", "message"),
    [
        ({"method": "nope"}, InvalidInputError, "unknown method 'nope'"),
        ({"model": "ur99"}, InvalidInputError, "unknown robot model 'ur99'"),
        ({"tool": "pen"}, InvalidInputError, "unknown tool 'pen'"),
        ({"z_offset": 0.9}, InvalidInputError, r"--z-offset must be in \(0, 0.5\] m"),
        ({"target": None}, InvalidInputError, "pick-place needs --target"),
        (
            {"home": np.array([0.0, -90.0, 90.0, -90.0, -90.0, 0.0])},
            InvalidInputError,
            "--home: joint 2 = -90 rad is outside",
        ),
        ({"margins": [1.0, 2.0]}, InvalidInputError, "--margins needs 1 or 3 numbers"),
        ({"task": "missing.toml"}, TaskFileError, "task file 'missing.toml' does not exist"),
    ],
)
def test_bad_values_are_refused_before_a_run_folder(
    tmp_path: Path, changes: dict[str, Any], error: type[Exception], message: str
) -> None:
    out, given = tmp_path / "run", []
    with pytest.raises(error, match=message):
        run(_request(_kinematic(out, given), **changes))
    assert not out.exists()
    assert given == []  # refused before the run options were even made


def test_a_frame_in_the_table_is_refused_before_a_run_folder(tmp_path: Path) -> None:
    out, given = tmp_path / "run", []
    low = np.array([-0.45, 0.25, -0.05, 3.14159, 0.0, 0.0])  # the TCP 5 cm under the table
    with pytest.raises(Exception, match="below the table"):
        run(_request(_kinematic(out, given), start=low, tool="none"))
    assert not out.exists()


def test_a_request_for_a_program_writes_it_instead(tmp_path: Path) -> None:
    path = tmp_path / "pp.script"
    summary, failure = run(_request(ProgramTarget(path=str(path)), gripper_tool_output=1))
    assert failure is None
    assert summary["program"] == [str(path)]
    text = path.read_text()
    assert "movej(" in text
    assert "set_tool_digital_out(1, True)" in text  # the gripper closes on tool output 1
    assert summary["moves"] > 0 and summary["streamed_plan_s"] > 0
    with pytest.raises(InvalidInputError, match="--send needs --host"):
        run(_request(ProgramTarget(path=str(tmp_path / "b.script"), send=True)))
    assert not (tmp_path / "b.script").exists()


def test_a_program_checks_its_speed_as_a_run_does(tmp_path: Path) -> None:
    path = tmp_path / "pp.script"
    with pytest.raises(InvalidInputError, match=r"--speed: speed fraction must be in \(0, 1\]"):
        run(_request(ProgramTarget(path=str(path), speed=2.0)))
    assert not path.exists()
    slow, _ = run(_request(ProgramTarget(path=str(path), speed=0.25)))
    fast, _ = run(_request(ProgramTarget(path=str(tmp_path / "f.script"), speed=1.0)))
    assert slow["streamed_plan_s"] > fast["streamed_plan_s"]  # the speed times the plan
