"""``urctl.runs.draw.run``: one call from the command line's plain values (and a task file)
to a drawing, a plan, a resumed drawing or a program."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from urctl.errors import InvalidInputError, UrctlError
from urctl.export.deliver import ProgramTarget
from urctl.runs.draw import DrawRequest, PlanOnly, export_strokes, run
from urctl.runs.options import RunOptions

#: Three strokes (the SVG of tests/test_cli_draw.py) on an 80 mm sheet: a drawing the
#: kinematic backend draws in a few seconds.
SVG = """<svg xmlns="http://www.w3.org/2000/svg" width="60mm" height="60mm" viewBox="0 0 60 60">
<path d="M10 10 L30 10 L30 30" fill="none" stroke="black"/>
<path d="M40 40 L55 45" fill="none" stroke="black"/>
<path d="M10 50 L15 40 L20 50" fill="none" stroke="black"/>
</svg>
"""


@pytest.fixture(scope="module")
def svg(tmp_path_factory: pytest.TempPathFactory) -> str:
    p = tmp_path_factory.mktemp("svg") / "three.svg"
    p.write_text(SVG)
    return str(p)


def _kinematic(out: Path, given: list[tuple[str | None, float | None]]) -> Any:
    """Run options on the kinematic backend in ``out``; records what the run layer passed."""

    def options_for(backend: str | None, speed: float | None) -> RunOptions:
        given.append((backend, speed))
        return RunOptions(backend=backend or "kinematic", speed=speed, out=str(out), json=True)

    return options_for


def test_a_request_draws_the_image_and_reports_it(svg: str, tmp_path: Path) -> None:
    out, given = tmp_path / "run", []
    report, err = run(DrawRequest(how=_kinematic(out, given), image=svg, paper="80x80"))
    assert err is None
    assert given == [(None, None)]  # no task file: nothing for the options to take
    assert report["success"] is True
    assert report["strokes_done"] == report["strokes"] == 3
    assert {"plan.json", "plan.svg", "log.jsonl", "report.json"} <= {p.name for p in out.iterdir()}
    assert json.loads((out / "plan.json").read_text())["paper_mm"] == [80.0, 80.0]


def test_the_task_file_fills_what_the_command_line_leaves_out(svg: str, tmp_path: Path) -> None:
    task = tmp_path / "job.toml"
    task.write_text('paper = "90x90"\nmethod = "dls"\nspeed = 0.3\nbackend = "kinematic"\n')
    out, given = tmp_path / "plan", []
    report, err = run(DrawRequest(how=PlanOnly(out=str(out)), image=svg, task=str(task)))
    assert err is None and report["plan_only"] is True and report["fits_workspace"] is True
    assert report["paper_mm"] == [90.0, 90.0]  # the file's paper: the request kept a4's default
    plan = json.loads((out / "plan.json").read_text())
    assert plan["method"] == "dls" and plan["speed"] == 0.3 and plan["backend"] == "kinematic"
    assert not (out / "log.jsonl").exists()  # planned, nothing drawn
    # and for a drawing, the file's backend and speed reach the run options
    run(DrawRequest(how=_kinematic(tmp_path / "run", given), image=svg, task=str(task)))
    assert given == [("kinematic", 0.3)]


@pytest.mark.parametrize(
    ("changes", "message", "options_made"),
    [
        ({"method": "tj"}, "unknown drawing method 'tj'", False),
        ({"image": None}, "draw needs an IMAGE", True),
        ({"pen_speed": 5.0}, "--pen-speed must be 0.001-1.0", True),
        ({"trace": "outline"}, "--trace mode", True),
        ({"corner": np.array([-3.0, 0.0, 0.0, np.pi, 0.0, 0.0])}, "does not fit", True),
        ({"margins": [1.0, 2.0]}, "--margins needs 1 or 3 numbers", True),
    ],
)
def test_bad_values_are_refused_before_a_run_folder(
    svg: str, tmp_path: Path, changes: dict[str, Any], message: str, options_made: bool
) -> None:
    out, given = tmp_path / "run", []
    request = DrawRequest(how=_kinematic(out, given), image=svg, paper="80x80")
    with pytest.raises(UrctlError, match=message):
        run(dataclasses.replace(request, **changes))
    assert not out.exists()
    # the run options are checked first (as the command line always did), the scheme before
    assert given == ([(None, None)] if options_made else [])


def test_a_resumed_drawing_with_nothing_left_runs_nothing(svg: str, tmp_path: Path) -> None:
    out, given = tmp_path / "run", []
    run(DrawRequest(how=_kinematic(out, given), image=svg, paper="80x80"))
    log = (out / "log.jsonl").read_text()
    report, err = run(DrawRequest(how=_kinematic(out, given), resume=str(out)))
    assert err is None
    assert report == {"already_drawn": True, "strokes": 3, "out": str(out)}
    assert (out / "log.jsonl").read_text() == log  # nothing was drawn again


def test_a_request_for_a_program_writes_it_and_export_reads_the_strokes_back(
    svg: str, tmp_path: Path
) -> None:
    path, strokes, out, given = tmp_path / "d.script", tmp_path / "s.json", tmp_path / "run", []
    summary, err = run(
        DrawRequest(
            how=_kinematic(out, given),
            program=ProgramTarget(path=str(path)),
            image=svg,
            paper="80x80",
            strokes_out=str(strokes),
        )
    )
    assert err is None and summary["program"] == [str(path)] and summary["parts"] == 1
    assert path.read_text().startswith("def urctl_drawing")
    assert given == [(None, None)]  # the run options are checked, as for a drawing
    assert not out.exists() and not strokes.exists()  # a program is all that is written
    # the strokes of a plan, exported on their own, make the same program
    plan_only = PlanOnly(out=str(tmp_path / "p"))
    run(DrawRequest(how=plan_only, image=svg, paper="80x80", strokes_out=str(strokes)))
    again = export_strokes(
        str(strokes), None, "ur5", ProgramTarget(path=str(tmp_path / "e.script"))
    )
    assert again["moves"] == summary["moves"]
    with pytest.raises(InvalidInputError, match=r"--speed: speed fraction must be in \(0, 1\]"):
        export_strokes(str(strokes), None, "ur5", ProgramTarget(path=str(path), speed=2.0))
