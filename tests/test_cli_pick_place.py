"""``urctl pick-place``: the --json report schema, the report folder, task files, faults,
and a killed run (issues 5 and 9)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from urctl.cli.main import main
from urctl.reports.rundir import read_log

START = "-0.45,0.25,0.02,3.14159,0,0"
TARGET = "-0.40,-0.30,0.02,3.14159,0,0"
NAMES = [
    "home",
    "above_pick",
    "at_pick",
    "grip",
    "above_pick",
    "above_place",
    "at_place",
    "release",
    "above_place",
]
TOP_KEYS = {
    "method": str,
    "model": str,
    "backend": str,
    "success": bool,
    "total_duration_s": float,
    "max_joint_speed_ratio": float,
    "min_table_clearance_m": float,
    "collisions": (int, type(None)),  # None: no contact model (not measured)
    "object_final_error_m": (float, type(None)),
}
WP_KEYS = {
    "name": str,
    "position_error_m": float,
    "rotation_error": float,
    "duration_s": float,
    "steps": int,
}


def run(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def pick_place(capsys, out, *extra, backend="kinematic"):
    return run(
        capsys,
        "pick-place",
        "--backend",
        backend,
        "--start",
        START,
        "--target",
        TARGET,
        "--out",
        str(out),
        *extra,
    )


def check_schema(rep):
    for key, typ in TOP_KEYS.items():
        assert key in rep, key
        assert isinstance(rep[key], typ) or (typ is float and isinstance(rep[key], int)), (
            key,
            rep[key],
        )
    assert [w["name"] for w in rep["waypoints"]] == NAMES
    for w in rep["waypoints"]:
        for key, typ in WP_KEYS.items():
            assert isinstance(w[key], typ) or (typ is float and isinstance(w[key], int)), (key, w)


def test_json_report_schema_and_the_report_folder(capsys, tmp_path):
    out = tmp_path / "run"
    code, stdout, err = pick_place(capsys, out, "--method", "rr", "--json")
    assert code == 0, err
    rep = json.loads(stdout)  # stdout is only the JSON
    check_schema(rep)
    assert rep["method"] == "rr" and rep["model"] == "ur5" and rep["backend"] == "kinematic"
    assert rep["success"] is True and rep["collisions"] is None  # kinematic: not measured
    assert rep["object_final_error_m"] is None  # the kinematic backend has no cube
    # The CLI's tolerances (0.1 mm, 1e-3) hold at every exact waypoint (the raised ones are
    # passed through on a blend)
    assert all(
        w["position_error_m"] <= 1e-4 and w["rotation_error"] <= 1e-3
        for w in rep["waypoints"]
        if not w["pass_through"]
    )
    assert [w["name"] for w in rep["waypoints"] if w["pass_through"]] == [
        "above_pick",
        "above_pick",
        "above_place",
    ]
    split = rep["time_split"]
    assert sum(split.values()) == pytest.approx(rep["total_duration_s"], abs=1e-6)
    assert rep["lower_bound_s"] > rep["planned_s"] > 0  # blending beats stopping
    names = {p.name for p in out.iterdir()}
    assert {"report.json", "errors.png", "joints.png", "log.jsonl"} <= names
    assert not any(n.endswith(".tmp") for n in names)
    assert json.loads((out / "report.json").read_text()) == rep
    for png in ("errors.png", "joints.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    log = read_log(out / "log.jsonl")
    events = [r["event"] for r in log if "event" in r]
    assert events[:2] == ["log_start", "start"] and events[-1] == "end"
    assert events.count("waypoint") == 9 and "grip" in events and "release" in events
    assert len(log) == len((out / "log.jsonl").read_text().splitlines())  # every line parses


def test_a_flange_in_the_table_is_refused_before_motion(capsys, tmp_path):
    # no tool: the flange 5 mm above the table puts the wrist-3 link inside its 10 mm margin
    # (at 2 cm the meshes' shape is clear of it: the exact model accepts that start)
    low = START.replace(",0.02,", ",0.005,")
    assert low != START
    code, _, err = pick_place(
        capsys, tmp_path / "r", "--method", "ik", "--tool", "none", "--start", low
    )
    assert code == 2  # bad input: nothing moved
    assert "start frame is in collision" in err and "the table" in err


def test_human_output_has_the_table_and_the_summary(capsys, tmp_path):
    # without a tool the flange itself goes to the frames: raised 10 cm so the wrist clears
    # the table (at z = 0.02 the collision model refuses the start frame, as it should)
    code, stdout, err = pick_place(
        capsys,
        tmp_path / "h",
        "--method",
        "ik",
        "--tool",
        "none",
        "--start",
        "-0.45,0.25,0.12,3.14159,0,0",
        "--target",
        "-0.40,-0.30,0.12,3.14159,0,0",
    )
    assert code == 0, err
    for name in ("above_pick", "at_place", "release"):
        assert name in stdout
    assert "success" in stdout and "report.json" in stdout


def test_task_file_and_command_line_override(capsys, tmp_path):
    task = tmp_path / "job.toml"
    task.write_text(
        f'start = [{START}]\ntarget = [{TARGET}]\nmethod = "dls"\nz_offset = 0.1\n'
        'backend = "kinematic"\n'
    )
    code, stdout, err = run(
        capsys, "pick-place", "--task", str(task), "--out", str(tmp_path / "a"), "--json"
    )
    assert code == 0, err
    rep = json.loads(stdout)
    assert rep["method"] == "dls" and rep["backend"] == "kinematic"
    code, stdout, err = run(
        capsys,
        "pick-place",
        "--task",
        str(task),
        "--method",
        "tj",
        "--out",
        str(tmp_path / "b"),
        "--json",
    )
    assert code == 0, err
    assert json.loads(stdout)["method"] == "tj"  # the command line wins


def test_malformed_task_file_names_the_key_and_line(capsys, tmp_path):
    task = tmp_path / "job.toml"
    task.write_text(f"start = [{START}]\n\n# the place\ntarget = [1, 2, 3]\n")
    code, stdout, err = run(
        capsys,
        "pick-place",
        "--task",
        str(task),
        "--backend",
        "kinematic",
        "--out",
        str(tmp_path / "o"),
    )
    assert code == 2 and stdout == ""
    assert (
        err
        == f"urctl: error: {task}:4: target must be a list of 6 numbers x, y, z, rx, ry, rz (m, rad) "
        'or the command line\'s comma form "x,y,z,rx,ry,rz", got [1, 2, 3]\n'
    )
    assert not (tmp_path / "o").exists()  # refused before the run folder was made


@pytest.mark.parametrize(
    "spec", ["protective-stop@1.5s", "disconnect@step:700", "stall@1.2s", "emergency-stop@0.2s"]
)
def test_injected_fault_exits_3_with_a_resume_hint(capsys, tmp_path, spec):
    out = tmp_path / "f"
    # a failed run writes its report and log; plots only when asked (--plots: one case)
    asked = spec.startswith("stall")
    extra = ("--plots",) if asked else ()
    code, stdout, err = pick_place(capsys, out, "--inject", spec, "--json", *extra)
    assert code == 3
    assert err.count("\n") == 1 and err.startswith("urctl: error: ") and "Traceback" not in err
    assert "the robot was stopped" in err and "run the task again" in err and str(out) in err
    rep = json.loads(stdout)
    kind = spec.split("@")[0].replace("-", "_")  # the FaultKind value a real robot reports
    assert rep["success"] is False and rep["fault"]["kind"] == kind
    assert json.loads((out / "report.json").read_text())["fault"] == rep["fault"]
    assert (out / "errors.png").is_file() == (out / "joints.png").is_file() == asked
    assert asked or rep["plots_skipped"] == "the run failed; --plots writes them"
    log = read_log(out / "log.jsonl")
    kinds = [r["event"] for r in log if "event" in r]
    assert "fault" in kinds and kinds[-1] == "end"
    t_fault = next(r["t"] for r in log if r.get("event") == "fault")
    assert max(r["t"] for r in log if "q" in r) <= t_fault + 1e-9  # nothing logged after it


# -- a killed process (issue 9) ----------------------------------------------------------


def _urctl():
    return [sys.executable, "-m", "urctl.cli.main"]


def _wait_for_text(path: Path, needle: str, timeout: float, proc: subprocess.Popen) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if path.exists() and needle in path.read_text(encoding="utf-8", errors="replace"):
            return
        if proc.poll() is not None:
            pytest.fail(f"the run ended (exit {proc.returncode}) first: {proc.stderr.read()!r}")
        time.sleep(0.01)
    raise AssertionError(f"{needle!r} did not appear in {path} within {timeout} s")


@pytest.mark.sim
@pytest.mark.slow
def test_sigkill_mid_run_leaves_a_readable_log_and_no_half_report(tmp_path):
    out = tmp_path / "killed"
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.Popen(
        # --speed 0.1: a long run (~16 s of robot time, ~3 s wall), so the kill lands mid-run.
        [
            *_urctl(),
            "pick-place",
            "--backend",
            "sim",
            "--method",
            "ik",
            "--start",
            START,
            "--target",
            TARGET,
            "--out",
            str(out),
            "--json",
            "--speed",
            "0.1",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
    )
    try:
        # Mid-run for sure: the cube has been gripped (~6 s of robot time in), then a little more.
        _wait_for_text(out / "log.jsonl", '"event":"grip"', timeout=90, proc=proc)
        time.sleep(0.3)
        assert proc.poll() is None, "the run finished before it could be killed"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    text = (out / "log.jsonl").read_text(encoding="utf-8")
    lines = text.split("\n")
    complete = lines[:-1]  # the last piece may be cut by the kill; every complete line parses
    records = [json.loads(line) for line in complete]
    assert records[0]["event"] == "log_start" and records[1]["event"] == "start"
    assert "grip" in [r.get("event") for r in records]
    assert sum("q" in r for r in records) > 50  # > 1 s of robot time at 50 Hz
    assert "end" not in [r.get("event") for r in records]
    assert not (out / "report.json").exists() and not (out / "report.json.tmp").exists()


def test_slow_speed_fraction_still_completes_with_tj(capsys, tmp_path):
    # Regression: rr/tj/dls moves once had a fixed 5 s budget whatever --speed was, and tj at
    # --speed 0.1 did not reach above_place in time.
    code, stdout, err = pick_place(
        capsys, tmp_path / "slow", "--method", "tj", "--speed", "0.1", "--json"
    )
    assert code == 0, err
    rep = json.loads(stdout)
    assert rep["success"] and rep["max_joint_speed_ratio"] <= 0.1 + 1e-9  # the --speed fraction


@pytest.mark.sim
@pytest.mark.slow
def test_json_report_in_sim_has_the_cube_and_contacts(capsys, tmp_path):
    out = tmp_path / "sim"
    code, stdout, err = pick_place(capsys, out, "--method", "dls", "--json", backend="sim")
    assert code == 0, err
    rep = json.loads(stdout)
    check_schema(rep)
    assert rep["backend"] == "sim" and rep["success"] is True
    assert (
        isinstance(rep["object_final_error_m"], float) and rep["object_final_error_m"] <= 5e-3
    )  # issue 5
    assert rep["collisions"] == 0 and rep["collision_detail"]["total"] == 0
    assert {"report.json", "errors.png", "joints.png", "log.jsonl"} <= {
        p.name for p in out.iterdir()
    }


# -- task-file messages: the file, its line and its key; the CLI flag only for CLI values ----


@pytest.mark.parametrize(
    ("extra", "line", "words"),
    [
        ('method = "RR"\n', 3, ["method must be one of", "(write 'rr')"]),
        ("home = [0, -90, 90, -90, -90, 0]\n", 3, ["home", "like degrees", "radians"]),
        ("z_offset = 1\n", 3, ["z_offset must be in (0, 0.5] m"]),
        ('tool = "pen"\n', 3, ["tool must be one of gripper, none for pick-place"]),
    ],
)
def test_task_file_errors_name_file_line_and_key(capsys, tmp_path, extra, line, words):
    task = tmp_path / "job.toml"
    task.write_text(f"start = [{START}]\ntarget = [{TARGET}]\n{extra}")
    out = tmp_path / "o"
    code, stdout, err = run(
        capsys, "pick-place", "--task", str(task), "--backend", "kinematic", "--out", str(out)
    )
    assert code == 2 and stdout == ""
    assert err.startswith(f"urctl: error: {task}:{line}: "), err
    for w in words:
        assert w in err, err
    assert "--z-offset" not in err and "--method" not in err and "--home" not in err
    assert not out.exists()


def test_task_file_in_the_comma_form_runs(capsys, tmp_path):
    task = tmp_path / "job.toml"
    task.write_text(f'start = "{START}"\ntarget = "{TARGET}"\n')
    code, stdout, err = run(
        capsys, "pick-place", "--task", str(task), "--backend", "kinematic",
        "--out", str(tmp_path / "o"), "--json",
    )  # fmt: skip
    assert code == 0, err
    assert json.loads(stdout)["success"] is True


def test_a_task_file_without_target_says_what_to_add(capsys, tmp_path):
    task = tmp_path / "job.toml"
    task.write_text(f"start = [{START}]\n")
    code, _, err = run(capsys, "pick-place", "--task", str(task), "--backend", "kinematic")
    assert code == 2
    assert f"task file {task} has no target" in err and "target = [x, y, z, rx, ry, rz]" in err
    assert "needs --target (or a --task file" not in err


def test_the_report_has_the_final_state_and_lists_its_files(capsys, tmp_path):
    out = tmp_path / "o"
    code, stdout, err = run(
        capsys, "pick-place", "--start", START, "--target", TARGET, "--backend", "kinematic",
        "--out", str(out),
    )  # fmt: skip
    assert code == 0, err
    rep = json.loads((out / "report.json").read_text())
    assert len(rep["final_q"]) == 6 and len(rep["final_tcp_pose"]) == 6
    assert str(out / "report.json") in rep["files"] and str(out / "errors.png") in rep["files"]
    lines = stdout.splitlines()
    assert f"run folder: {out}" in lines
    for f in rep["files"]:
        assert f"  wrote {f}" in lines


def test_the_summary_names_what_each_clearance_measures_and_blended_waypoints(capsys, tmp_path):
    from urctl.cli.pick_place import clearance_text, waypoint_error_text

    # the texts, exactly
    assert waypoint_error_text({"position_error_m": 0.0854834, "pass_through": True}) == (
        "passed within 85.5 mm (blended)"
    )
    assert waypoint_error_text({"position_error_m": 3.77e-5, "pass_through": False}) == "0.0377"
    rep = {"min_table_clearance_m": 0.02, "min_clearance_m": 0.001}
    rep["closest_pair"] = ["finger_left", "the table"]
    assert clearance_text(rep) == (
        "TCP at least 20.0 mm above the table, closest approach 1.0 mm: finger_left to the table"
    )
    # and a run's summary and report: the closest pair is named in both
    code, stdout, err = pick_place(capsys, tmp_path / "run")
    assert code == 0, err
    rep = json.loads((tmp_path / "run" / "report.json").read_text())
    a, b = rep["closest_pair"]
    assert a and b
    assert f"closest approach {rep['min_clearance_m'] * 1000:.1f} mm: {a} to {b}" in stdout
    assert "passed within" in stdout and "(blended)" in stdout and "(passed)" not in stdout


# -- an approach the straight line from 0.15 m cannot take (issue 24) ----------------------


def _shelf(tmp_path, z):
    """A 20 x 20 cm board, 2 cm thick, at height ``z`` over the pick."""
    path = tmp_path / f"shelf{z}.toml"
    path.write_text(
        f'[[obstacles]]\ntype = "box"\ncenter = [-0.45, 0.25, {z}]\nsize = [0.2, 0.2, 0.02]\n'
    )
    return str(path)


def test_a_pick_under_a_shelf_lowers_its_approach_and_says_so(capsys, tmp_path):
    out = tmp_path / "run"
    code, stdout, err = pick_place(capsys, out, "--scene", _shelf(tmp_path, 0.46))
    assert code == 0, err
    assert (
        "approach above the start lowered to 0.12 m: at 0.15 m wrist_2_link is 19.1 mm into "
        "obstacle 1 (box at [-0.45, 0.25, 0.46])"
    ) in " ".join(stdout.split())
    rep = json.loads((out / "report.json").read_text())
    assert rep["success"] and rep["approach_m"] == {"pick": 0.12, "place": 0.15}
    assert rep["approach_notes"] == [
        "approach above the start lowered to 0.12 m: at 0.15 m wrist_2_link is 19.1 mm into "
        "obstacle 1 (box at [-0.45, 0.25, 0.46])"
    ]


def test_a_pick_no_approach_reaches_is_refused_naming_options_and_leaves_no_folder(
    capsys, tmp_path
):
    out = tmp_path / "run"
    code, stdout, err = pick_place(capsys, out, "--scene", _shelf(tmp_path, 0.35))
    assert code == 2 and stdout == ""
    assert err == (
        "urctl: error: start frame: no straight approach from above is clear at any height "
        "from 0.15 m down to 0.05 m (at 0.15 m wrist_3_link is 43.0 mm into obstacle 1 (box at "
        "[-0.45, 0.25, 0.35]); at 0.05 m wrist_2_link is 29.1 mm into obstacle 1 (box at "
        "[-0.45, 0.25, 0.35])); move the start frame (--start) or the obstacle (--scene)\n"
    )
    assert not out.exists()  # refused before the folder, the robot and the video


@pytest.mark.slow
def test_in_the_simulator_the_lowered_approach_picks_and_places_the_cube(capsys, tmp_path):
    """Under a board 0.38 m over the pick only the lowest approach (0.05 m) is clear: the
    simulated gripper still grips the cube (its open fingertips come in 20 mm above its top)
    and places it, with no contact but the grip's."""
    out = tmp_path / "sim"
    code, stdout, err = pick_place(
        capsys, out, "--scene", _shelf(tmp_path, 0.38), "--json", backend="sim"
    )
    assert code == 0, err
    rep = json.loads(stdout)
    assert rep["approach_m"] == {"pick": 0.05, "place": 0.15}
    assert rep["success"] and rep["collisions"] == 0
    assert rep["object_final_error_m"] <= 5e-3  # issue 5's bound
