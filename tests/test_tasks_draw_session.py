"""The drawing session's plan state (plan.json) and resume point."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from urctl.errors import InvalidInputError, UrctlError
from urctl.tasks.draw.session import PlanState, default_corner, first_undone_stroke, split_trace


def _state(obstacles=None) -> PlanState:
    return PlanState(
        strokes=[np.array([[0.0, 0.0], [10.0, 0.0]]), np.array([[5.0, 5.0], [5.0, 9.0]])],
        paper_mm=(100.0, 80.0),
        T_base_paper=np.eye(4),
        method="ik",
        model="ur5",
        pen_speed=0.05,
        lift=0.01,
        speed=0.5,
        plan={"plan_time_s": 0.1, "pen_up_travel_m": 0.0, "pen_down_length_m": 0.014},
        image="x.png",
        obstacles=obstacles,
    )


def test_plan_json_keeps_its_keys_and_round_trips(tmp_path: Path) -> None:
    box = [{"type": "box", "center": [0.4, 0.0, 0.1], "size": [0.1, 0.1, 0.1]}]
    for obstacles, keys in ((None, 11), (box, 12)):
        doc = _state(obstacles).to_dict()
        assert len(doc) == keys and ("obstacles" in doc) == (obstacles is not None)
        (tmp_path / "plan.json").write_text(json.dumps(doc))
        back = PlanState.load(tmp_path, "--resume X")
        assert back.to_dict() == doc


def test_plan_json_errors_name_what_is_missing(tmp_path: Path) -> None:
    with pytest.raises(InvalidInputError, match=r"no plan\.json there"):
        PlanState.load(tmp_path, "--resume X")
    (tmp_path / "plan.json").write_text("{")
    with pytest.raises(InvalidInputError, match="unreadable"):
        PlanState.load(tmp_path, "--resume X")
    doc = _state().to_dict()
    del doc["lift"], doc["strokes"]
    (tmp_path / "plan.json").write_text(json.dumps(doc))
    with pytest.raises(InvalidInputError, match="lacks strokes, lift; it is not a plan"):
        PlanState.load(tmp_path, "--resume X")


def test_first_undone_stroke_and_trace_split() -> None:
    log = [{"event": "stroke_done", "stroke": k} for k in (0, 1, 3)] + [{"t": 0.0, "q": []}]
    assert first_undone_stroke(log) == 2
    assert first_undone_stroke([]) == 0
    t = np.array([[0.0, 0.0], [1.0, 0.0], [5.0, 0.0], [6.0, 0.0], [6.5, 0.0]])
    assert [len(s) for s in split_trace([t])] == [2, 3]  # the 4 mm jump is a bounce
    # the default sheet is centred 0.5 m in front of the base
    np.testing.assert_allclose(default_corner((200.0, 100.0))[:2], [-0.6, -0.05])


def test_tcp_trace_is_fk_of_the_joints_while_the_tip_is_on_the_paper() -> None:
    from urctl.backends.base import PEN
    from urctl.kinematics import fk, ik
    from urctl.models import model
    from urctl.tasks.draw import T_base_paper_from_tcp
    from urctl.tasks.draw.session import tcp_trace_mm

    m = model("ur5")
    T_paper = T_base_paper_from_tcp(default_corner((100.0, 80.0)))
    T_flange_tcp = np.linalg.inv(PEN.T_tool0_tcp)
    qs = []
    # along paper x at 2 mm below the surface (drawing), then 5 mm above it (pen up)
    for x_mm, z_m in [(10.0, -0.002), (20.0, -0.002), (30.0, -0.002), (30.0, 0.005)]:
        T = T_paper.copy()
        T[:3, 3] = T_paper[:3, :3] @ [x_mm / 1000, 0.04, z_m] + T_paper[:3, 3]
        T_goal = T @ np.diag([1.0, -1.0, -1.0, 1.0])  # pen pointing into the paper
        sols = ik(m, T_goal @ T_flange_tcp)
        qs.append(sols[0])
        # the solution really puts the TCP there (IK round trip, 1e-9 m)
        np.testing.assert_allclose(
            fk(m, sols[0], frame="tcp", T_tool0_tcp=PEN.T_tool0_tcp)[:3, 3],
            T_goal[:3, 3],
            atol=1e-9,
        )
    pts = tcp_trace_mm(m, np.array(qs), T_paper)
    # the three contact samples, in paper mm (to the 1e-3 mm rounding of the trace); the
    # lifted one is not on the paper and is left out
    np.testing.assert_allclose(pts, [[10.0, 40.0], [20.0, 40.0], [30.0, 40.0]], atol=1e-3)
    assert tcp_trace_mm(m, np.zeros((0, 6)), T_paper) == []


def test_check_fit_refuses_what_the_run_refuses() -> None:
    from urctl.tasks.draw import T_base_paper_from_tcp
    from urctl.tasks.draw.session import check_fit

    good = _state()
    good.T_base_paper = T_base_paper_from_tcp(default_corner(good.paper_mm))
    check_fit(good)
    far = _state()
    far.T_base_paper = T_base_paper_from_tcp(np.array([-3.0, 0, 0, np.pi, 0, 0]))
    with pytest.raises(UrctlError, match="does not fit the workspace"):
        check_fit(far)
    slow = _state()
    slow.pen_speed = 5.0
    with pytest.raises(InvalidInputError, match="--pen-speed"):
        check_fit(slow)
