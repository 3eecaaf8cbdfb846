"""Timing statistics of the emulated controller: when the client's servoJ packets arrive."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: A pause between servoJ packets longer than this (s) ends a servo stream.
STREAM_GAP_S = 0.1


@dataclass
class ServoStats:
    """Arrival times (perf_counter, s) of servoJ packets, to measure the client's period."""

    arrivals: list[float] = field(default_factory=list)
    max_kept: int = 60000

    def add(self, t: float) -> None:
        if len(self.arrivals) >= self.max_kept:
            del self.arrivals[: self.max_kept // 2]
        self.arrivals.append(t)

    def reset(self) -> None:
        self.arrivals.clear()

    def summary(self) -> dict[str, Any]:
        """Statistics of the intervals between servoJ packets within the latest stream (a
        gap over :data:`STREAM_GAP_S` starts a new stream); ``count`` is all packets."""
        a = np.asarray(self.arrivals)
        if a.size < 3:
            return {"count": int(a.size)}
        gaps = np.nonzero(np.diff(a) > STREAM_GAP_S)[0]
        stream = a[gaps[-1] + 1 :] if gaps.size else a
        if stream.size < 3:
            return {"count": int(a.size), "stream_count": int(stream.size)}
        d = np.diff(stream)
        return {
            "count": int(a.size),
            "stream_count": int(stream.size),
            "mean_period_s": float(np.mean(d)),
            "median_period_s": float(np.median(d)),
            "p99_period_s": float(np.percentile(d, 99)),
            "max_period_s": float(np.max(d)),
            "span_s": float(stream[-1] - stream[0]),
        }
