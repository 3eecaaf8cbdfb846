"""Run folders, the JSON Lines log and atomic reports (issue 9)."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from urctl.errors import InvalidInputError
from urctl.reports.rundir import RunLogger, make_run_dir, read_log, write_json_atomic


def test_make_run_dir_creates_the_given_folder(tmp_path):
    out = make_run_dir(str(tmp_path / "a" / "b"), "move")
    assert out.is_dir() and list(out.iterdir()) == []  # the write probe is removed


def test_default_run_dirs_are_fresh_even_within_one_second(tmp_path):
    dirs = {make_run_dir(None, "pick-place", root=str(tmp_path)) for _ in range(3)}
    assert len(dirs) == 3
    assert all(d.parent == tmp_path and d.name.startswith("pick-place-") for d in dirs)


def test_unwritable_out_folder_is_one_clear_error(tmp_path):
    f = tmp_path / "a-file"
    f.write_text("x")
    with pytest.raises(InvalidInputError) as exc:
        make_run_dir(str(f / "sub"), "move")
    msg = str(exc.value)
    assert str(f / "sub") in msg and "--out" in msg and "\n" not in msg


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root can write anywhere")
def test_read_only_out_folder_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(InvalidInputError, match="cannot write"):
            make_run_dir(str(ro / "x"), "move")
    finally:
        ro.chmod(0o700)


def test_write_json_atomic_writes_clean_json_and_no_temporary(tmp_path):
    p = tmp_path / "report.json"
    write_json_atomic(
        p,
        {
            "a": np.float64(1.5),
            "b": np.arange(3),
            "nan": float("nan"),
            "inf": np.inf,
            "ok": np.bool_(True),
            "n": np.int64(7),
        },
    )
    assert json.loads(p.read_text()) == {
        "a": 1.5,
        "b": [0, 1, 2],
        "nan": None,
        "inf": None,
        "ok": True,
        "n": 7,
    }
    assert sorted(x.name for x in tmp_path.iterdir()) == ["report.json"]


def test_a_failed_rename_leaves_the_old_report_whole(tmp_path, monkeypatch):
    p = tmp_path / "report.json"
    write_json_atomic(p, {"version": 1})

    def boom(src, dst):
        raise OSError("disk on fire")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        write_json_atomic(p, {"version": 2, "big": list(range(10000))})
    assert json.loads(p.read_text()) == {"version": 1}


def test_an_unserialisable_report_leaves_the_old_report_whole(tmp_path):
    p = tmp_path / "report.json"
    write_json_atomic(p, {"version": 1})
    with pytest.raises(TypeError):
        write_json_atomic(p, {"version": 2, "bad": object()})
    assert json.loads(p.read_text()) == {"version": 1}


def test_an_unserialisable_report_leaves_no_temporary(tmp_path):
    p = tmp_path / "report.json"
    with pytest.raises(TypeError):
        write_json_atomic(p, {"bad": object()})
    assert not (tmp_path / "report.json.tmp").exists()


def test_run_logger_rate_limits_samples_but_keeps_every_event(tmp_path):
    log = RunLogger(tmp_path / "log.jsonl", rate_hz=50.0)
    dt = 0.002
    for k in range(1001):  # 2 s of robot time at 500 Hz
        log(k * dt, np.zeros(6), np.ones(6), 1e-3, float("nan"))
        if k % 100 == 0:
            log.event("tick", t=k * dt, k=k, value=np.float64(k) / 3)
    log.sample(0.0005, np.zeros(6), np.zeros(6), 0.0, 0.0, force=True)
    log.close()
    lines = read_log(tmp_path / "log.jsonl")
    samples = [r for r in lines if "q" in r]
    events = [r for r in lines if "event" in r]
    forced = samples.pop()
    assert forced["t"] == 0.0005
    # At most 50 Hz: 2 s give at most 101 samples; a sample is due every 0.02 s, taken at
    # the first 2 ms step at or after it, so gaps are 0.02 s plus at most one step.
    t = np.array([r["t"] for r in samples])
    assert 2.0 / 0.022 <= len(samples) <= 101
    assert np.all(np.diff(t) >= 0.02 - 1e-9) and np.all(np.diff(t) <= 0.02 + dt + 1e-9)
    assert [r["event"] for r in events] == ["log_start"] + ["tick"] * 11
    assert samples[0] == {"t": 0.0, "q": [0.0] * 6, "q_cmd": [1.0] * 6, "pe": 1e-3, "re": None}
    assert log.lines == len(lines)
    # Writes after close are ignored, not an error.
    log.event("late")
    assert len(read_log(tmp_path / "log.jsonl")) == len(lines)


def test_every_line_is_on_disk_while_the_run_goes(tmp_path):
    p = tmp_path / "log.jsonl"
    log = RunLogger(p)
    log.event("waypoint", t=1.0, name="at_pick")
    log.sample(1.0, np.zeros(6), np.zeros(6), 0.0, 0.0)
    # Not closed: what a killed process would leave.
    text = p.read_text()
    assert text.endswith("\n") and len(text.splitlines()) == 3
    assert all(json.loads(line) for line in text.splitlines())
    log.close()


def test_read_log_skips_a_truncated_last_line(tmp_path):
    p = tmp_path / "log.jsonl"
    log = RunLogger(p)
    log.event("a")
    log.event("b")
    log.close()
    with open(p, "a") as f:
        f.write('{"t": 1.0, "q": [0.1, 0.2')  # killed mid-line
    assert [r["event"] for r in read_log(p)] == ["log_start", "a", "b"]


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-(10**12), 10**12) | st.floats() | st.text(max_size=20),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4)
    ),
    max_leaves=12,
)


@given(
    st.lists(
        st.tuples(
            st.text(min_size=1, max_size=12),
            st.dictionaries(
                st.text(min_size=1, max_size=8).filter(lambda k: k not in ("t", "event", "kind")),
                json_values,
                max_size=4,
            ),
        ),
        max_size=8,
    )
)
def test_log_fuzz_every_line_is_one_json_object(tmp_path_factory, events):
    p = tmp_path_factory.mktemp("log") / "log.jsonl"
    log = RunLogger(p)
    for kind, data in events:
        log.event(kind, t=0.5, **data)
    log.close()
    raw = p.read_text(encoding="utf-8").split("\n")
    assert raw[-1] == ""  # ends with a newline
    parsed = [json.loads(line) for line in raw[:-1]]  # strict: every line parses alone
    assert len(parsed) == len(events) + 1
    for (kind, _), rec in zip(events, parsed[1:], strict=True):
        assert rec["event"] == kind and rec["t"] == 0.5


@given(json_values)
def test_atomic_report_fuzz_round_trips_finite_values(tmp_path_factory, value):
    p = tmp_path_factory.mktemp("rep") / "report.json"
    write_json_atomic(p, {"v": value})
    back = json.loads(p.read_text())["v"]

    def same(a, b):
        if isinstance(a, float) and not math.isfinite(a):
            return b is None  # non-finite numbers become null, never invalid JSON
        if isinstance(a, dict):
            return set(a) == set(b) and all(same(a[k], b[k]) for k in a)
        if isinstance(a, list):
            return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
        return a == b

    assert same(value, back)
