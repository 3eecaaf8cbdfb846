"""Scene files: each error names the file, the line of the key at fault and the key; an
obstacle wholly below the table is refused."""

from __future__ import annotations

import pytest

from urctl.errors import SceneFileError
from urctl.tasks.scenefile import load_scene_file

TWO = """# two obstacles
[[obstacles]]
type = "sphere"
center = [-0.3, 0.3, 0.15]
radius = 0.05

[[obstacles]]
type = "box"
center = [-0.1, 0.45, 0.25]
size = [0.4, -0.02, 0.5]
rpy = [0, 0, 0]
"""


def _error(tmp_path, text: str) -> str:
    p = tmp_path / "s.toml"
    p.write_text(text)
    with pytest.raises(SceneFileError) as e:
        load_scene_file(p)
    msg = str(e.value)
    assert "\n" not in msg
    return msg.replace(str(p), "s.toml")


def test_a_bad_value_names_the_line_of_its_key(tmp_path):
    assert _error(tmp_path, TWO) == (
        "s.toml:10: obstacle 2: box size y must be a positive length up to 20.0 m, got -0.02 "
        "(metres, not mm)"
    )


def test_an_unknown_key_names_its_own_line(tmp_path):
    text = TWO.replace("size = [0.4, -0.02, 0.5]", "size = [0.4, 0.02, 0.5]").replace(
        "rpy = [0, 0, 0]", "colour = 'red'"
    )
    assert _error(tmp_path, text) == (
        "s.toml:11: obstacle 2: unknown key 'colour' for a box; expected center, size, rpy, name"
    )


def test_a_missing_key_names_the_tables_header(tmp_path):
    text = '[[obstacles]]\ntype = "sphere"\ncenter = [0, 0, 0.2]\n'
    assert (
        _error(tmp_path, text) == "s.toml:1: obstacle 1: a sphere needs 'radius' (center, radius)"
    )


@pytest.mark.parametrize(
    ("table", "top"),
    [
        ('type = "sphere"\ncenter = [-0.3, 0.3, -0.15]\nradius = 0.05', "-0.100"),
        ('type = "box"\ncenter = [-0.3, 0.3, -0.2]\nsize = [0.1, 0.1, 0.2]', "-0.100"),
        ('type = "cylinder"\ncenter = [-0.3, 0.3, -0.3]\nradius = 0.05\nheight = 0.4', "-0.100"),
    ],
)
def test_an_obstacle_wholly_below_the_table_is_refused(tmp_path, table, top):
    text = "[[obstacles]]\n" + table + "\n"
    kind = table.split('"')[1]
    center = table.split("center = ")[1].split("\n")[0]
    center = str([float(v) for v in center.strip("[]").split(",")])
    assert _error(tmp_path, text) == (
        f"s.toml:3: obstacle 1: the {kind} at {center} lies wholly below the table (its top is "
        f"at z = {top} m, the table top at z = 0 of world); positions are in the robot's base "
        "frame, metres: raise it above the table or drop it"
    )


def test_an_obstacle_through_the_table_is_kept(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('[[obstacles]]\ntype = "box"\ncenter = [-0.3, 0.3, 0.0]\nsize = [0.1, 0.1, 0.2]\n')
    assert len(load_scene_file(p).obstacles) == 1


# -- named cameras (``--camera NAME``, issue 24) ------------------------------------------

_CAMERA = """[[obstacles]]
type = "sphere"
center = [-0.3, 0.3, 0.15]
radius = 0.05

[[cameras]]
name = "door"
eye = [-1.2, -0.9, 0.7]
target = [-0.3, 0.1, 0.2]
fovy = 50
"""


def test_a_scene_files_cameras_are_read(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(_CAMERA)
    scene = load_scene_file(p)
    assert len(scene.obstacles) == 1
    (cam,) = scene.cameras
    assert (cam.name, cam.eye, cam.target, cam.fovy) == (
        "door",
        (-1.2, -0.9, 0.7),
        (-0.3, 0.1, 0.2),
        50.0,
    )


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            ("fovy = 50", "fov = 50"),
            "s.toml:6: camera 1: unknown key 'fov'; a camera has name, eye, target, fovy",
        ),
        (
            ('name = "door"', 'name = "top"'),
            "s.toml:6: camera 1: the name 'top' is one of the video's own cameras (auto, front, "
            "side, top, iso, overview); pick another",
        ),
        (
            ("eye = [-1.2, -0.9, 0.7]", "eye = [-1.2, -0.9]"),
            "s.toml:6: camera 1: camera door: eye must be 3 finite numbers (m)",
        ),
        (
            ("fovy = 50", "fovy = 170"),
            "s.toml:6: camera 1: camera door: fovy must be 10-120 deg, got 170.0",
        ),
        (
            ("target = [-0.3, 0.1, 0.2]", "target = [-1.2, -0.9, 0.2]"),
            "s.toml:6: camera 1: camera door: looking straight up or down leaves its image's "
            "up undefined; move the eye a little sideways",
        ),
    ],
)
def test_a_bad_camera_is_refused_naming_its_table(tmp_path, change, message):
    p = tmp_path / "s.toml"
    p.write_text(_CAMERA.replace(*change))
    with pytest.raises(SceneFileError) as exc:
        load_scene_file(p)
    assert str(exc.value) == f"{p.parent}/{message}"
