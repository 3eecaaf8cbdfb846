"""`urctl calibration` against a local primary-interface server, and `--calibration FILE`."""

from __future__ import annotations

import json

import numpy as np
import pytest

import urctl
from test_calibration_conf import CONF
from test_calibration_primary import calibrated, serve
from urctl.calibration.primary import robot_state_message, version_message
from urctl.cli.main import main

HOME = "0,-1.5707963267948966,1.5707963267948966,-1.5707963267948966,-1.5707963267948966,0"


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_calibration_from_a_socket_saves_a_file_every_command_reads(capsys, tmp_path):
    m = calibrated("ur5e")
    port, t = serve(version_message() + robot_state_message(m))
    cal = tmp_path / "cal.toml"
    code, out, err = run(
        capsys, "calibration", "--host", "127.0.0.1", "--port", str(port), "--save", str(cal)
    )
    t.join(5.0)
    assert code == 0, err
    assert "ur5e calibration from primary 127.0.0.1" in out and "saved" in out
    code, out, err = run(capsys, "fk", HOME, "--calibration", str(cal), "--json")
    assert code == 0, err
    got = np.array(json.loads(out)["T_base_tool0"])
    q = np.array([float(x) for x in HOME.split(",")])
    # The calibrated model's FK, bit for bit (float64 on the wire and repr in the file)...
    np.testing.assert_array_equal(got, urctl.fk(m, q))
    # ...which differs from the nominal one by the deltas' effect (sub-mm deltas: > 0.1 mm).
    nominal = urctl.fk(urctl.model("ur5e"), q)
    assert np.linalg.norm(got[:3, 3] - nominal[:3, 3]) > 1e-4
    # The override ends with the command: the library's nominal model is untouched.
    assert urctl.model("ur5e").is_nominal_ur_geometry


def test_ik_with_calibration_reaches_the_calibrated_pose(capsys, tmp_path):
    m = calibrated("ur5")
    cal = tmp_path / "cal.toml"
    urctl.calibration.save(m, cal)
    q = np.array([0.3, -1.2, 1.4, -1.7, -1.5, 0.2])
    pose = ",".join(repr(float(x)) for x in urctl.se3.pose_to_vector(urctl.fk(m, q)))
    code, out, err = run(capsys, "ik", pose, "--calibration", str(cal), "--json")
    assert code == 0, err
    sols = np.array([s for s in json.loads(out)["solutions"] if s is not None], dtype=float)
    ok = np.all(np.isfinite(sols), axis=-1)
    # 1e-8 rad: the pose text carries ~1e-16 relative precision; far from singularities.
    assert np.min(np.max(np.abs(sols[ok] - q), axis=-1)) < 1e-8


def test_from_conf_needs_the_model_and_saves(capsys, tmp_path):
    conf = tmp_path / "calibration.conf"
    conf.write_text(CONF)
    code, out, err = run(capsys, "calibration", "--from-conf", str(conf))
    assert code == 2 and "needs --model" in err and err.count("\n") == 1
    cal = tmp_path / "cal.toml"
    code, out, err = run(
        capsys,
        "calibration",
        "--from-conf",
        str(conf),
        "--model",
        "ur10",
        "--save",
        str(cal),
        "--json",
    )
    assert code == 0, err
    doc = json.loads(out)
    assert doc["model"] == "ur10"
    np.testing.assert_allclose(doc["delta_d"], [4e-4, 0, 0, -3e-4, 5e-4, 2e-4], atol=1e-15)
    assert urctl.calibration.load(cal).name == "ur10-calibrated"


@pytest.mark.parametrize(
    ("text", "match"),
    [(None, "not found"), ('model = "ur5"\n', r"\[dh\] is missing")],
)
def test_bad_calibration_file_is_one_line_exit_2(capsys, tmp_path, text, match):
    cal = tmp_path / "cal.toml"
    if text is not None:
        cal.write_text(text)
    code, _out, err = run(capsys, "fk", HOME, "--calibration", str(cal))
    assert (
        code == 2
        and err.startswith("urctl: error: calibration file")
        and match.replace("\\", "") in err
    )
    assert err.count("\n") == 1 and str(cal) in err


def test_model_and_calibration_must_agree(capsys, tmp_path):
    cal = tmp_path / "cal.toml"
    urctl.calibration.save(calibrated("ur5e"), cal)
    code, _out, err = run(capsys, "fk", HOME, "--model", "ur10", "--calibration", str(cal))
    assert code == 2 and "is for a ur5e" in err


def test_unreachable_host_is_one_line_exit_3(capsys):
    import socket

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    code, _out, err = run(
        capsys, "calibration", "--host", "127.0.0.1", "--port", str(port), "--timeout", "1"
    )
    assert code == 3 and "cannot connect" in err and err.count("\n") == 1
