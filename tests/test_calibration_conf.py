"""urctl.calibration.conf and the cal.toml files: parse, save, load, clear errors."""

from __future__ import annotations

import numpy as np
import pytest

import urctl
from urctl import calibration
from urctl.calibration.conf import parse_conf, read_conf
from urctl.errors import InvalidInputError

CONF = """\
# written by the controller
[mounting]
delta_theta = [ 1e-3, -0.0005, 0.0007, 0, -0.0004, 0 ]
delta_a = [ 0.0002, 0.0006, -0.0004, 0, 0, 0 ]
delta_d = [ 0.0004, 0, 0, -0.0003, 0.0005, 0.0002 ]
delta_alpha = [ 0.001, -0.0008, 0.0005, 0.0003, 0, 0 ]
joint_checksum = [ 1, 2, 3, 4, 5, 6 ]

[other]
delta_a = [ 9, 9, 9, 9, 9, 9 ]
"""


def test_parse_reads_the_mounting_section_only():
    got = parse_conf(CONF)
    np.testing.assert_array_equal(got["delta_a"], [0.0002, 0.0006, -0.0004, 0, 0, 0])
    np.testing.assert_array_equal(got["delta_theta"][:3], [1e-3, -0.0005, 0.0007])


def test_read_conf_adds_the_deltas_to_the_nominal_table(tmp_path):
    p = tmp_path / "calibration.conf"
    p.write_text(CONF)
    m = read_conf(p, "ur5e")
    base = urctl.model("ur5e")
    np.testing.assert_allclose(m.d - base.d, [4e-4, 0, 0, -3e-4, 5e-4, 2e-4], atol=1e-15)
    np.testing.assert_allclose(m.q_offset, [1e-3, -5e-4, 7e-4, 0, -4e-4, 0], atol=1e-15)
    assert m.name == "ur5e-calibrated"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (CONF.replace("delta_d =", "delta_x ="), r"\[mounting\] delta_d is missing"),
        (CONF.replace("[ 0.0004, 0, 0,", "[ 0.0004, 0,"), "delta_d must have 6"),
        (CONF.replace("[ 0.0004, 0, 0,", "[ 0.0004, zero, 0,"), "delta_d holds a value"),
        (
            CONF.replace("[ 0.0004, 0, 0, -0.0003, 0.0005, 0.0002 ]", "0.0004"),
            "delta_d must be a list",
        ),
    ],
)
def test_bad_conf_names_the_file_and_key(tmp_path, text, match):
    p = tmp_path / "calibration.conf"
    p.write_text(text)
    with pytest.raises(InvalidInputError, match=match) as exc:
        read_conf(p, "ur5")
    assert str(p) in str(exc.value) and "\n" not in str(exc.value)


def test_cal_toml_round_trip_is_exact(tmp_path):
    p = tmp_path / "calibration.conf"
    p.write_text(CONF)
    m = read_conf(p, "ur10")
    path = calibration.save(m, tmp_path / "cal.toml", source="test")
    back = calibration.load(path)
    assert back.name == "ur10-calibrated"
    for attr in ("d", "a", "alpha", "q_offset", "q_min", "qd_max"):
        np.testing.assert_array_equal(getattr(back, attr), getattr(m, attr))


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('model = "ur5"\n', r"table \[dh\] is missing"),
        ("model = 5\n[dh]\n", 'key "model"'),
        (
            'model = "ur7"\n[dh]\ntheta=[0,0,0,0,0,0]\na=[0,0,0,0,0,0]\nd=[0,0,0,0,0,0]\nalpha=[0,0,0,0,0,0]\n',
            'key "model"',
        ),
        ('model = "ur5"\n[dh]\ntheta = [0, 0]\n', "dh.theta must be a list of 6"),
        ("model = [\n", "not valid TOML"),
    ],
)
def test_bad_cal_toml_names_the_file_and_key(tmp_path, text, match):
    p = tmp_path / "cal.toml"
    p.write_text(text)
    with pytest.raises(InvalidInputError, match=match) as exc:
        calibration.load(p)
    assert str(p) in str(exc.value) and "\n" not in str(exc.value)


def test_missing_files_are_clear_errors(tmp_path):
    with pytest.raises(InvalidInputError, match="not found"):
        calibration.load(tmp_path / "nope.toml")
    with pytest.raises(InvalidInputError, match="not found"):
        read_conf(tmp_path / "nope.conf", "ur5")
