"""``urctl draw`` on the kinematic backend with a 3-stroke SVG: the run folder, an
interrupted drawing resumed at a random stroke, and --resume's errors (issue 9)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from urctl.cli.main import main
from urctl.reports.rundir import read_log

SVG = """<svg xmlns="http://www.w3.org/2000/svg" width="60mm" height="60mm" viewBox="0 0 60 60">
<path d="M10 10 L30 10 L30 30" fill="none" stroke="black"/>
<path d="M40 40 L55 45" fill="none" stroke="black"/>
<path d="M10 50 L15 40 L20 50" fill="none" stroke="black"/>
</svg>
"""


def run(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def svg(tmp_path_factory):
    p = tmp_path_factory.mktemp("svg") / "three.svg"
    p.write_text(SVG)
    return p


def draw(capsys, svg, out, *extra):
    return run(
        capsys,
        "draw",
        str(svg),
        "--paper",
        "80x80",
        "--backend",
        "kinematic",
        "--out",
        str(out),
        *extra,
    )


def stroke_done(out: Path) -> list[int]:
    return [r["stroke"] for r in read_log(out / "log.jsonl") if r.get("event") == "stroke_done"]


@pytest.fixture(scope="module")
def windows(svg, tmp_path_factory):
    """(pen_down t, stroke_done t) of each stroke in a clean run (deterministic timing)."""
    out = tmp_path_factory.mktemp("ref") / "run"
    assert (
        main(
            [
                "draw",
                str(svg),
                "--paper",
                "80x80",
                "--backend",
                "kinematic",
                "--out",
                str(out),
                "--json",
            ]
        )
        == 0
    )
    log = read_log(out / "log.jsonl")
    down = {r["stroke"]: r["t"] for r in log if r.get("event") == "pen_down"}
    done = {r["stroke"]: r["t"] for r in log if r.get("event") == "stroke_done"}
    return [(down[k], done[k]) for k in sorted(done)]


def test_a_drawing_writes_its_folder(capsys, svg, tmp_path):
    out = tmp_path / "d"
    code, stdout, err = draw(capsys, svg, out, "--json")
    assert code == 0, err
    rep = json.loads(stdout)
    assert (
        rep["success"]
        and rep["strokes"] == rep["strokes_done"] == 3
        and rep["backend"] == "kinematic"
    )
    names = {p.name for p in out.iterdir()}
    assert {"plan.json", "plan.svg", "log.jsonl", "report.json"} <= names
    assert not any(n.endswith(".tmp") for n in names)
    assert json.loads((out / "report.json").read_text()) == rep
    assert stroke_done(out) == [0, 1, 2]


def test_plan_only_moves_nothing(capsys, svg, tmp_path):
    out = tmp_path / "p"
    code, stdout, err = draw(capsys, svg, out, "--plan-only", "--json")
    assert code == 0, err
    assert json.loads(stdout)["plan_only"] is True
    assert not (out / "log.jsonl").exists()


# Two CLI drawings per example (~1 s): 5 examples keep the suite in budget. capsys is read
# (and so reset) after every CLI call, so sharing it between examples is safe.
@settings(
    max_examples=5,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(k=st.integers(0, 2), frac=st.floats(0.0, 0.95))
def test_resume_after_a_fault_at_a_random_stroke_covers_each_stroke_once(
    capsys, svg, windows, tmp_path_factory, k, frac
):
    out = tmp_path_factory.mktemp("resume") / "run"
    t0, t1 = windows[k]
    spec = f"{t0 + frac * (t1 - t0):.4f}"  # while stroke k is being drawn (pen down .. done)
    t_fault = float(spec)
    code, stdout, err = draw(capsys, svg, out, "--inject", f"protective-stop@{spec}s")
    assert code == 3
    # One message line (the transient progress bar leaves an empty line when not a tty).
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert f"urctl draw --resume {out}" in err and "the robot was stopped" in err
    first = stroke_done(out)
    assert first == list(range(k))
    faults = [r for r in read_log(out / "log.jsonl") if r.get("event") == "fault"]
    assert len(faults) == 1 and faults[0]["t"] >= t_fault - 1e-6  # the log rounds t to 1 us

    code, stdout, err = run(capsys, "draw", "--resume", str(out), "--json")
    assert code == 0, err
    rep = json.loads(stdout)
    assert rep["success"] and rep["resumed_from_stroke"] == k and rep["first_stroke"] == k
    every = stroke_done(out)
    assert sorted(every) == [0, 1, 2] and len(every) == 3  # each stroke exactly once
    starts = [r for r in read_log(out / "log.jsonl") if r.get("event") == "start"]
    assert [s["first_stroke"] for s in starts] == [0, k]
    assert json.loads((out / "report.json").read_text())["success"] is True


def test_resume_of_a_finished_drawing_does_nothing(capsys, svg, tmp_path):
    out = tmp_path / "done"
    assert draw(capsys, svg, out)[0] == 0
    before = (out / "log.jsonl").read_text()
    code, _stdout, err = run(capsys, "draw", "--resume", str(out))
    assert code == 0 and "already drawn" in " ".join(err.split())  # rich may wrap the line
    assert (out / "log.jsonl").read_text() == before


@pytest.mark.parametrize(
    ("setup", "words"),
    [
        ("missing", "no plan.json there"),
        ("corrupt", "plan.json is unreadable"),
        ("empty-folder", "no plan.json there"),
    ],
)
def test_resume_errors_are_one_line(capsys, tmp_path, setup, words):
    d = tmp_path / "r"
    if setup != "missing":
        d.mkdir()
    if setup == "corrupt":
        (d / "plan.json").write_text('{"strokes": [[[1, 2]')
    code, stdout, err = run(capsys, "draw", "--resume", str(d))
    assert code == 2 and stdout == ""
    assert err.startswith("urctl: error: ") and err.count("\n") == 1 and words in err


def test_resume_of_a_plan_without_strokes_is_bad_input(capsys, tmp_path):
    d = tmp_path / "r"
    d.mkdir()
    (d / "plan.json").write_text('{"method": "ik"}')
    code, _stdout, err = run(capsys, "draw", "--resume", str(d))
    assert code == 2 and "internal error" not in err


@pytest.mark.sim
@pytest.mark.slow
def test_resume_in_sim_draws_every_stroke_once_on_paper(capsys, svg, tmp_path):
    out = tmp_path / "sim"
    base = ["draw", str(svg), "--paper", "80x80", "--backend", "sim", "--out", str(out)]
    # Stroke 1 of 3 is drawn from 1.622 s (pen down) to 1.778 s (done) of robot time; the
    # simulation is deterministic, so the stall at 1.7 s lands mid-stroke 1.
    code, _, err = run(capsys, *base, "--inject", "stall@1.7s")
    assert code == 3 and f"urctl draw --resume {out}" in err
    assert stroke_done(out) == [0]
    code, stdout, err = run(capsys, "draw", "--resume", str(out), "--json")
    assert code == 0, err
    rep = json.loads(stdout)
    every = stroke_done(out)
    assert sorted(every) == [0, 1, 2] and len(every) == 3
    # The pen really touched the paper for every stroke (the recorded contact trace).
    assert rep["trace_strokes"] == [0, 1, 2]
    # The pen-tip trace stays within 0.5 mm of the strokes (a pen line's width).
    assert rep["max_path_deviation_m"] is not None and rep["max_path_deviation_m"] <= 5e-4
    assert rep["collisions"] == 0
