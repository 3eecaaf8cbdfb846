"""The emulator's servo-period statistics (``urctl.controller.stats``): the client's period
is measured between promptly read packets, so the emulator's own stalls at either end of a
stream do not shift it, while time the client lost is counted."""

from __future__ import annotations

import socket

import numpy as np
import pytest

from urctl.controller.rtde_server import RtdeConnection
from urctl.controller.stats import STREAM_GAP_S, ServoStats

P = 0.002


def stats_of(t, fresh=None) -> dict:
    s = ServoStats()
    for k, tk in enumerate(t):
        s.add(float(tk), True if fresh is None else bool(fresh[k]))
    return s.summary()


def test_a_regular_stream_has_the_nominal_mean_period():
    t = 100.0 + P * np.arange(5000)
    got = stats_of(t)
    # 1e-12 s: float differences of 2 ms steps near t = 100 s
    assert got["mean_period_s"] == pytest.approx(P, abs=1e-12)
    assert got["stream_count"] == 5000 and got["late_stamps"] == 0


@pytest.mark.parametrize("where", ["start", "end"])
def test_an_emulator_stall_at_either_end_does_not_shift_the_period(where):
    """The emulator is held up ~130 ms (as measured under load) at the start or the end of
    a stream: the packets that came meanwhile are read one after the other when it goes on,
    all stamped then; the last of them finds nothing more waiting (fresh)."""
    n = 5000
    t = 100.0 + P * np.arange(n)
    fresh = np.ones(n, dtype=bool)
    if where == "start":  # held from before the first packet until just after the 65th
        held = np.arange(65)
        t_read = t[64] + 0.0005
    else:  # held from the 4991st packet on until 120 ms after the last
        held = np.arange(n - 10, n)
        t_read = t[-1] + 0.12
    t[held] = t_read + 1e-6 * np.arange(held.size)
    fresh[held[:-1]] = False
    got = stats_of(t, fresh)
    raw = (t[-1] - t[0]) / (n - 1)
    assert abs(raw - P) > 0.01 * P  # the raw span: more than 1 % off
    # between fresh stamps (the stream's last excluded): each is within one packet interval
    # of its packet's arrival, so the mean is off by at most 2 periods over ~4900
    assert got["mean_period_s"] == pytest.approx(P, abs=2 * P / 4900)
    assert got["stream_count"] == n  # a gap before queued packets ends no stream
    assert got["late_stamps"] == held.size - 1


def test_time_the_client_lost_is_counted():
    t = 100.0 + P * np.arange(5000)
    t[2500:] += 0.05  # the client paused 50 ms mid-stream (its packets came late, fresh)
    got = stats_of(t)
    # measured up to the last packet but one (4998 intervals); 1e-12: float rounding
    assert got["mean_period_s"] == pytest.approx(P + 0.05 / 4998, abs=1e-12)


def test_a_pause_before_a_fresh_packet_starts_a_new_stream_one_before_a_queued_one_not():
    t = np.concatenate([100.0 + P * np.arange(100), 101.0 + P * np.arange(100)])
    assert 1.0 - 100 * P > STREAM_GAP_S
    assert stats_of(t)["stream_count"] == 100  # the client paused: a new stream
    fresh = np.ones(200, dtype=bool)
    fresh[100] = False  # read behind: the pause was the emulator's, not the client's
    assert stats_of(t, fresh)["stream_count"] == 200


def test_caught_up_tells_whether_more_data_waits_in_the_socket():
    a, b = socket.socketpair()
    try:
        conn = RtdeConnection(b, ctl=None)  # type: ignore[arg-type]
        assert conn._caught_up()
        a.sendall(b"xyz")
        deadline = 100
        while conn._caught_up() and deadline:  # the bytes reach b's buffer at once
            deadline -= 1
        assert not conn._caught_up()
        b.recv(3)
        assert conn._caught_up()
    finally:
        a.close()
        b.close()
