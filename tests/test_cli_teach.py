"""``urctl teach`` in-process against the ur_rtde stand-in (no physical robot exists here).

The stand-in (``tests/rtde_standin.py``) mirrors ur_rtde's call signatures; the CLI reaches
it through :func:`urctl.backends.rtde.set_interface_factory`'s module attribute. "Pressing
Enter" is ``urctl.cli.teach.read_line``, replaced by a function that first moves the
stand-in's arm as a person in freedrive would.
"""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from rtde_standin import StandinController
from urctl.backends import rtde as rtde_mod
from urctl.backends.base import GRIPPER, PEN
from urctl.cli import teach as teach_mod
from urctl.cli.main import main
from urctl.kinematics.fk import fk
from urctl.models import model
from urctl.se3 import pose_to_vector
from urctl.tasks.taskfile import load_task_file

#: Where the "person" leaves the arm (rad): tool pointing down, in front of the base.
Q_TAUGHT = [-0.6, -1.6, 1.9, -1.87, -1.57, 0.0]
#: update_task_file writes 6 decimals: 1e-6 m / rad is the round-trip resolution.
FILE_TOL = 1e-6


@pytest.fixture
def standin(monkeypatch):
    sc = StandinController(model="ur5", series="cb3")
    monkeypatch.setattr(rtde_mod, "INTERFACE_FACTORY", sc.interfaces)
    return sc


@pytest.fixture
def press_enter(monkeypatch, standin):
    prompts = []

    def fake(prompt):
        prompts.append(prompt)
        standin.move_by_hand(Q_TAUGHT)  # only allowed while freedrive is on
        return "\n"

    monkeypatch.setattr(teach_mod, "read_line", fake)
    return prompts


def expected_pose(tool):
    return pose_to_vector(
        fk(model("ur5"), np.array(Q_TAUGHT), frame="tcp", T_tool0_tcp=tool.T_tool0_tcp)
    )


def test_teach_records_the_tcp_pose_into_a_new_task_file(standin, press_enter, tmp_path, capsys):
    f = tmp_path / "task.toml"
    code = main(["teach", "--host", "10.0.0.5", "--save", str(f), "--name", "target", "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    data = load_task_file(f)
    assert np.allclose(data["target"], expected_pose(GRIPPER), atol=FILE_TOL)
    rep = json.loads(out)
    assert rep["name"] == "target" and rep["tool"] == "gripper"
    # The stand-in computes the TCP with urctl's own FK, so the nominal FK agrees (1e-6 mm).
    assert rep["nominal_fk_difference_mm"] < 1e-6
    # setTcp (gripper, 0.15 m), freedrive on, Enter, freedrive off, script stopped; no motion.
    assert standin.commands() == ["setTcp", "teachMode", "endTeachMode", "stopScript"]
    assert standin.reads["disconnect"] == 2  # control and receive
    assert standin.log[0].args[0] == [0.0, 0.0, 0.15, 0.0, 0.0, 0.0]
    assert "press Enter" in press_enter[0]


def test_teach_corner_uses_the_pen_and_keeps_other_lines(standin, press_enter, tmp_path, capsys):
    f = tmp_path / "task.toml"
    f.write_text('# my task\nstart = [-0.45, 0.25, 0.02, 3.14159, 0.0, 0.0]\nmethod = "rr"\n')
    code = main(["teach", "--host", "10.0.0.5", "--save", str(f), "--name", "corner"])
    _, err = capsys.readouterr()
    assert code == 0, err
    data = load_task_file(f)
    assert data["method"] == "rr" and data["start"][0] == -0.45
    assert np.allclose(data["corner"], expected_pose(PEN), atol=FILE_TOL)
    assert f.read_text().startswith("# my task\n")


def test_ctrl_c_ends_freedrive_and_writes_nothing(standin, monkeypatch, tmp_path, capsys):
    def interrupt(prompt):
        raise KeyboardInterrupt

    monkeypatch.setattr(teach_mod, "read_line", interrupt)
    f = tmp_path / "task.toml"
    code = main(["teach", "--host", "10.0.0.5", "--save", str(f)])
    capsys.readouterr()
    assert code == 130
    assert not f.exists()
    assert standin.commands()[:3] == ["setTcp", "teachMode", "endTeachMode"]
    assert not standin.teach


def test_closed_stdin_ends_freedrive_with_a_clear_error(standin, monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(sys, "stdin", open("/dev/null"))
    f = tmp_path / "task.toml"
    code = main(["teach", "--host", "10.0.0.5", "--save", str(f)])
    _, err = capsys.readouterr()
    assert code == 2 and "stdin is closed" in err
    assert not f.exists() and not standin.teach


def test_no_robot_at_the_address_is_one_line_exit_3(monkeypatch, tmp_path, capsys):
    sc = StandinController(model="ur5", series="cb3", refuse=True)
    monkeypatch.setattr(rtde_mod, "INTERFACE_FACTORY", sc.interfaces)
    code = main(["teach", "--host", "10.0.0.99", "--save", str(tmp_path / "t.toml")])
    _, err = capsys.readouterr()
    assert code == 3
    assert err.startswith("urctl: error:") and "10.0.0.99" in err
    assert len(err.strip().splitlines()) == 1


def test_bad_name_is_an_input_error(standin, tmp_path, capsys):
    code = main(
        ["teach", "--host", "10.0.0.5", "--save", str(tmp_path / "t.toml"), "--name", "home"]
    )
    _, err = capsys.readouterr()
    assert code == 2 and "start, target, corner" in err
    assert standin.commands() == []  # refused before connecting
