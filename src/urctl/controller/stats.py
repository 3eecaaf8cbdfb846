"""Timing statistics of the emulated controller: when the client's servoJ packets arrive."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: A pause between servoJ packets longer than this (s) ends a servo stream.
STREAM_GAP_S = 0.1


@dataclass
class ServoStats:
    """Arrival times (perf_counter, s) of servoJ packets, to measure the client's period.

    Each arrival is stamped by the emulator's reader thread when it has read the packet,
    which is late when the emulator itself was held up (its Python threads share the GIL
    and two cores with everything else). ``fresh`` says whether nothing else was waiting
    in the socket when the packet had been read: then it was read before the next packet
    came, so (for every packet but a stream's last) the stamp is good to one packet
    interval; otherwise the packet had been queued and its stamp is the emulator's delay,
    not the client's. The mean period is taken between the first and the last fresh
    packet of the stream (its very last excluded), and only a pause
    before a fresh packet ends a stream, so an emulator stall at either end of a stream
    (measured: 100+ ms under load) does not shift the client's measured period."""

    arrivals: list[float] = field(default_factory=list)
    fresh: list[bool] = field(default_factory=list)
    max_kept: int = 60000

    def add(self, t: float, fresh: bool = True) -> None:
        if len(self.arrivals) >= self.max_kept:
            del self.arrivals[: self.max_kept // 2]
            del self.fresh[: self.max_kept // 2]
        self.arrivals.append(t)
        self.fresh.append(bool(fresh))

    def reset(self) -> None:
        self.arrivals.clear()
        self.fresh.clear()

    def summary(self) -> dict[str, Any]:
        """Statistics of the intervals between servoJ packets within the latest stream (a
        pause over :data:`STREAM_GAP_S` before a fresh packet starts a new stream);
        ``count`` is all packets. ``mean_period_s`` is measured between the stream's first
        and last fresh packets (not its very last); ``late_stamps`` counts the packets the
        emulator read behind (stamped late by its own delay)."""
        a = np.asarray(self.arrivals)
        f = np.asarray(self.fresh, dtype=bool)
        if a.size < 3:
            return {"count": int(a.size)}
        gaps = np.nonzero((np.diff(a) > STREAM_GAP_S) & f[1:])[0]
        start = gaps[-1] + 1 if gaps.size else 0
        stream, sf = a[start:], f[start:]
        if stream.size < 3:
            return {"count": int(a.size), "stream_count": int(stream.size)}
        d = np.diff(stream)
        # the stream's last packet may have been read late with nothing after it waiting
        # (no packet followed): it is never an end point
        idx = np.nonzero(sf[:-1])[0]
        if idx.size >= 2 and idx[-1] > idx[0]:
            i, j = int(idx[0]), int(idx[-1])
        else:  # no two fresh stamps: the raw span
            i, j = 0, stream.size - 1
        return {
            "count": int(a.size),
            "stream_count": int(stream.size),
            "mean_period_s": float((stream[j] - stream[i]) / (j - i)),
            "median_period_s": float(np.median(d)),
            "p99_period_s": float(np.percentile(d, 99)),
            "max_period_s": float(np.max(d)),
            "span_s": float(stream[-1] - stream[0]),
            "late_stamps": int(np.count_nonzero(~sf)),
        }
