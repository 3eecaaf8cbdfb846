"""Units on the command line: joint angles outside the model's limits and rotation vectors
longer than a turn are refused up front on every command, with a hint when they look like
degrees; ``--deg`` takes degrees for joint angles and rotation vectors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from urctl.cli.main import main
from urctl.cli.parse import check_joint_values, parse_joints, parse_pose, parse_pose_vector
from urctl.errors import InvalidInputError
from urctl.models import model

DEG_HOME = "0,-90,90,-90,-90,0"
GOAL = "-0.4,0.3,0.2,3.14,0,0"
GOAL_DEG = "-0.4,0.3,0.2,180,0,0"
START = "-0.45,0.25,0.02,3.14159,0,0"
TARGET = "-0.45,-0.25,0.02,3.14159,0,0"


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize(
    "argv",
    [
        ["fk", DEG_HOME],
        ["fk", *DEG_HOME.split(",")],
        ["ik", GOAL, "--ref", DEG_HOME],
        ["ik", GOAL_DEG],
        ["plan", "--from-q", DEG_HOME, "--to", GOAL],
        ["plan", "--to-q", DEG_HOME],
        ["plan", "--to", GOAL_DEG],
        ["move", "--backend", "kinematic", "--from-q", DEG_HOME, "--to", GOAL],
        ["move", "--backend", "kinematic", "--to", GOAL_DEG],
        ["pick-place", "--backend", "kinematic", "--start", START, "--target", TARGET,
         "--home", DEG_HOME],
        ["pick-place", "--backend", "kinematic", "--start", "-0.45,0.25,0.02,180,0,0",
         "--target", TARGET],
        ["pose", "--backend", "kinematic", "--from-q", DEG_HOME],
    ],
)  # fmt: skip
def test_degrees_are_refused_with_a_hint_before_anything_runs(capsys, tmp_path, argv):
    code, out, err = (
        run(capsys, *argv, "--out", str(tmp_path / "o"))
        if argv[0]
        in (
            "move",
            "pick-place",
        )
        else run(capsys, *argv)
    )
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "like degrees" in err and "--deg" in err, err
    assert not (tmp_path / "o").exists()


def test_fk_with_deg_equals_fk_in_radians(capsys):
    code, out, _ = run(capsys, "fk", "--deg", DEG_HOME, "--json")
    assert code == 0
    r = json.loads(out)
    np.testing.assert_allclose(r["q"], model("ur5").home, atol=1e-12)  # 90 deg = pi/2


def test_ik_and_plan_with_deg(capsys):
    code, out, _ = run(capsys, "ik", "--deg", "-0.4,0.3,0.2,180,0,0", "--json")
    assert code == 0
    code2, out2, _ = run(capsys, "ik", f"-0.4,0.3,0.2,{math.pi},0,0", "--json")
    assert code2 == 0
    a, b = json.loads(out), json.loads(out2)
    assert a["selected"] == b["selected"]
    np.testing.assert_allclose(a["solutions"][a["selected"]], b["solutions"][b["selected"]])
    code, out, err = run(capsys, "plan", "--deg", "--to-q", "10,-90,90,-90,-90,0", "--json")
    assert code == 0, err
    assert json.loads(out)["final_q"][0] == pytest.approx(math.radians(10))


def test_pick_place_with_deg(capsys, tmp_path):
    code, out, err = run(
        capsys,
        "pick-place",
        "--backend",
        "kinematic",
        "--deg",
        "--start",
        "-0.45,0.25,0.02,180,0,0",
        "--target",
        "-0.45,-0.25,0.02,180,0,0",
        "--home",
        DEG_HOME,
        "--out",
        str(tmp_path / "pp"),
        "--json",
    )
    assert code == 0, err
    r = json.loads(out)
    assert r["success"] and len(r["final_q"]) == 6 and len(r["final_tcp_pose"]) == 6


def test_parser_functions():
    m = model("ur5")
    np.testing.assert_allclose(parse_joints(DEG_HOME, deg=True, model=m), m.home)
    T = parse_pose("0,0,0.5,0,0,90", deg=True)
    np.testing.assert_allclose(T[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(parse_pose_vector("1,2,3,0,0,180", deg=True)[5], math.pi)
    # exactly 2 pi is a full turn (allowed); just beyond is refused, without a degrees hint
    # when the numbers are too big for degrees
    parse_pose(f"0,0,0,0,0,{2 * math.pi}")
    with pytest.raises(InvalidInputError, match="more than one turn"):
        parse_pose("0,0,0,0,0,6.3")
    with pytest.raises(InvalidInputError) as exc:
        parse_pose("0,0,0,0,0,5000")
    assert "degrees" not in str(exc.value)
    with pytest.raises(InvalidInputError, match=r"joint 1 .* outside") as exc:
        check_joint_values(np.array([7.0, 0, 0, 0, 0, 0]), m, "--from-q")
    assert str(exc.value).startswith("--from-q")
    with pytest.raises(InvalidInputError) as exc:
        check_joint_values(np.array([1000.0, 0, 0, 0, 0, 0]), m)
    assert "degrees" not in str(exc.value)  # 1000 is not an angle in degrees either
