"""Shared run set-up: ``--dry-run`` (every check of a real run, on the kinematic backend,
nothing moved) and no run folder on bad input."""

from __future__ import annotations

import importlib.util
import json

import pytest

from rtde_standin import StandinController
from urctl.backends import rtde as rtde_mod
from urctl.cli.main import main

GOAL = "-0.4,0.3,0.2,3.14,0,0"
START = "-0.45,0.25,0.02,3.14159,0,0"
TARGET = "-0.45,-0.25,0.02,3.14159,0,0"
PP = ["pick-place", "--start", START, "--target", TARGET]
HAVE_MUJOCO = importlib.util.find_spec("mujoco") is not None


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def cwd(tmp_path, monkeypatch):
    """A fresh working directory: a default run folder (runs/...) would appear in it."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


# -- dry runs -----------------------------------------------------------------------------


@pytest.mark.skipif(not HAVE_MUJOCO, reason="the sim backend needs mujoco")
@pytest.mark.parametrize("argv", [["move", "--to", GOAL], PP])
def test_dry_run_checks_on_the_kinematic_backend_and_keeps_no_folder(capsys, cwd, argv):
    # --video is valid for the chosen (sim) backend: accepted, and dropped in the dry run
    code, out, err = run(capsys, *argv, "--backend", "sim", "--video", "--dry-run", "--json")
    assert code == 0, err
    r = json.loads(out)
    assert r["dry_run"] is True and r["dry_run_for"] == "sim" and r["backend"] == "kinematic"
    assert "video" not in r and r["final_q"] and r["final_tcp_pose"]
    assert not list(cwd.iterdir())  # nothing written here: the temporary folder is not kept


def test_dry_run_with_out_keeps_the_folder(capsys, tmp_path):
    out = tmp_path / "dry"
    code, stdout, err = run(
        capsys, "move", "--backend", "kinematic", "--to", GOAL, "--dry-run", "--out", str(out)
    )
    assert code == 0, err
    assert (out / "report.json").is_file() and json.loads((out / "report.json").read_text())[
        "dry_run"
    ]
    assert f"run folder: {out}" in stdout and "dry run" in stdout


def _scene(tmp_path, name, text):
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return str(p)


SPHERE_AT_GOAL = '[[obstacles]]\ntype = "sphere"\ncenter = [-0.4, 0.3, 0.2]\nradius = 0.08\n'
WALL_AT_HOME = '[[obstacles]]\ntype = "box"\ncenter = [-0.45, 0.0, 0.2]\nsize = [0.3, 0.04, 0.4]\n'


@pytest.mark.parametrize(
    ("argv", "code", "words"),
    [
        (["move", "--to", "1.4,0.3,0.2,3.14,0,0"], 1, "out of reach"),
        (["move", "--to", GOAL, "--scene", "{sphere}"], 2, "collision"),
        (["move", "--to", GOAL, "--speed", "5"], 2, "speed fraction"),
        (["move", "--to", GOAL, "--tool-speed", "0"], 2, "speed"),
        ([*PP, "--scene", "{wall}"], 1, "collision"),
        ([*PP[:3], "--target", "-0.45,-0.25,-0.2,3.14159,0,0"], 1, "table"),
        ([*PP, "--z-offset", "2"], 2, "--z-offset"),
    ],
)
def test_dry_run_fails_where_the_real_run_fails(capsys, tmp_path, argv, code, words):
    argv = [
        a.replace("{sphere}", _scene(tmp_path, "sphere", SPHERE_AT_GOAL)).replace(
            "{wall}", _scene(tmp_path, "wall", WALL_AT_HOME)
        )
        for a in argv
    ]
    real = run(capsys, *argv, "--backend", "kinematic", "--out", str(tmp_path / "real"))
    dry = run(capsys, *argv, "--backend", "kinematic", "--dry-run")
    assert real[0] == code, real[2]
    assert dry[0] == code, dry[2]  # the same verdict as the real run
    assert words in dry[2] and dry[2].count("\n") == 1


def test_dry_run_on_the_robot_reads_its_joints_and_moves_nothing(capsys, monkeypatch):
    q_robot = [-0.6, -1.6, 1.9, -1.87, -1.57, 0.0]
    sc = StandinController(model="ur5", series="cb3", q0=q_robot)
    monkeypatch.setattr(rtde_mod, "INTERFACE_FACTORY", sc.interfaces)
    code, out, err = run(
        capsys,
        "move",
        "--backend",
        "rtde",
        "--host",
        "10.0.0.9",
        "--by",
        "0,0,0.05",
        "--dry-run",
        "--json",
    )
    assert code == 0, err
    r = json.loads(out)
    assert r["dry_run_for"] == "rtde" and r["backend"] == "kinematic"
    assert not [c for c in sc.commands() if c in ("servoJ", "moveJ", "speedJ", "moveL")]
    # the dry run starts where the robot is: its speed default (0.25) is kept too
    assert r["max_joint_speed_ratio"] <= 0.25 + 1e-9


def test_dry_run_on_the_robot_still_needs_a_host(capsys, cwd):
    code, _, err = run(capsys, "move", "--backend", "rtde", "--to", GOAL, "--dry-run")
    assert code == 2 and "--host" in err
    assert not list(cwd.iterdir())


# -- no run folder on bad input -----------------------------------------------------------

BAD = [
    (["move", "--to", GOAL, "--backend", "rtde"], "--host"),
    (["move", "--to", GOAL, "--backend", "kinematic", "--video"], "--video needs the sim"),
    ([*PP, "--backend", "kinematic", "--video"], "--video needs the sim"),
    ([*PP, "--backend", "rtde"], "--host"),
    (["move", "--to", GOAL, "--backend", "kinematic", "--inject", "meteor@1s"], "meteor"),
    ([*PP, "--backend", "kinematic", "--inject", "meteor@1s"], "meteor"),
    (["move", "--to", GOAL, "--backend", "rtde", "--host", "x", "--inject", "stall@1s"], "inject"),
]


@pytest.mark.parametrize(("argv", "words"), BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_bad_input_leaves_no_run_folder(capsys, cwd, argv, words):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert words in err and err.count("\n") == 1
    assert not list(cwd.iterdir())  # no runs/<kind>-<time> folder
    code, out, err = run(capsys, *argv, "--out", str(cwd / "given"))
    assert code == 2 and not (cwd / "given").exists()  # nor the --out folder


def test_pick_place_dry_run_on_the_robot_moves_nothing(capsys, monkeypatch):
    sc = StandinController(model="ur5", series="cb3")
    monkeypatch.setattr(rtde_mod, "INTERFACE_FACTORY", sc.interfaces)
    code, out, err = run(
        capsys, *PP, "--backend", "rtde", "--host", "10.0.0.9", "--dry-run", "--json"
    )
    assert code == 0, err
    r = json.loads(out)
    assert r["dry_run_for"] == "rtde" and r["success"] is True
    assert not [c for c in sc.commands() if c in ("servoJ", "moveJ", "speedJ", "moveL")]
