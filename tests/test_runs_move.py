"""``urctl.runs.move.run``: one call from the command line's plain values to a run or a program."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from urctl.errors import InvalidInputError
from urctl.export.deliver import ProgramTarget
from urctl.runs.move import MoveRequest, run
from urctl.runs.options import RunOptions

#: A goal in front of the UR5, tool pointing down (base, m and rad).
GOAL = np.array([-0.4, 0.2, 0.3, np.pi, 0.0, 0.0])


def _request(how: Any, **changes: Any) -> MoveRequest:
    request = MoveRequest(
        model="ur5",
        method="ik",
        how=how,
        to=GOAL,
        by=None,
        frame="base",
        from_q=None,
        straight=False,
        tool_speed=0.25,
        tol_p=1e-4,
        tol_r=1e-3,
        scene=None,
        margins=None,
        goal_text=None,
    )
    return dataclasses.replace(request, **changes)


def test_a_request_runs_the_move_and_reports_it(tmp_path: Path) -> None:
    out = tmp_path / "run"
    report, failure = run(_request(RunOptions(backend="kinematic", out=str(out))))
    assert failure is None
    assert report["converged"] is True
    # the tolerance the request asked for (1e-4 m)
    assert report["position_error_m"] < 1e-4
    assert report["margins"] == {
        "table_mm": 10.0,
        "obstacle_mm": 10.0,
        "self_mm": 5.0,
        "touch_mm": -1.0,
    }
    assert (out / "report.json").is_file()


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"method": "nope"}, "unknown method 'nope'"),
        ({"model": "ur99"}, "unknown robot model 'ur99'"),
        ({"frame": "tool"}, "--frame applies to --by only"),
        ({"from_q": np.array([0.0, -90.0, 90.0, -90.0, -90.0, 0.0])}, "they look like degrees"),
        ({"margins": [1.0, 2.0]}, "--margins needs 1 or 3 numbers"),
        ({"tol_p": -1.0}, "tol_p must be a positive number"),
    ],
)
def test_bad_values_are_refused_before_a_run_folder(
    tmp_path: Path, changes: dict[str, Any], message: str
) -> None:
    out = tmp_path / "run"
    with pytest.raises(InvalidInputError, match=message):
        run(_request(RunOptions(backend="kinematic", out=str(out)), **changes))
    assert not out.exists()


def test_a_request_for_a_program_writes_it_instead(tmp_path: Path) -> None:
    path = tmp_path / "move.script"
    summary, failure = run(_request(ProgramTarget(path=str(path))))
    assert failure is None
    assert summary["program"] == [str(path)]
    assert "movej(" in path.read_text()
    with pytest.raises(InvalidInputError, match="--send needs --host"):
        run(_request(ProgramTarget(path=str(path), send=True)))
