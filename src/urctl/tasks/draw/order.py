"""Stroke ordering to minimise pen-up travel.

The pen-up travel of an ordering is the sum of the distances from each stroke's end to the
next stroke's start (the move from and to the pen's rest position is not counted, as in
vpype's ``pen_up_length``). A stroke may be drawn in either direction.

Method: a greedy nearest-end tour built with a k-d tree (scipy's ``cKDTree``), then local
search to a local optimum of

* 2-opt with reversal (reversing a run of strokes and each stroke in it), first by neighbour
  lists (k nearest endpoints, Bentley's don't-look queue), then by a full vectorised sweep
  over all pairs so the result is 2-opt optimal like vpype's ``linesort --two-opt``;
* Or-opt: moving a run of 1-3 strokes elsewhere, either way round.

Units are those of the points (mm in the planner).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl.errors import InvalidInputError
from urctl.tasks.draw._deps import ckdtree as _cKDTree

__all__ = [
    "StrokeOrder",
    "greedy_order",
    "improve_order",
    "order_strokes",
    "pen_up_travel",
    "reloop_closed_strokes",
]

#: Gains smaller than this (units of the points) are rounding noise, not improvements.
_EPS = 1e-9
#: Nearest endpoints examined per endpoint by the neighbour-list local search.
DEFAULT_NEIGHBOURS = 6
#: Longest run of strokes moved by one Or-opt move.
OR_OPT_MAX_RUN = 3
#: Longest run (positions) the neighbour-list search reverses or moves over: its list-based
#: tour costs O(span) per move, so on tens of thousands of strokes unbounded moves would
#: dominate. Longer 2-opt reversals are still found by the vectorised full sweep.
MAX_MOVE_SPAN = 1000
#: Iterated-local-search kicks per stroke (each a local double-bridge + re-descent).
DEFAULT_KICKS_PER_STROKE = 1
#: Longest run swapped by a double-bridge kick (local kicks work best on large tours).
KICK_MAX_RUN = 30


@dataclass(frozen=True)
class StrokeOrder:
    """A drawing order: ``index[k]`` is the stroke drawn k-th, ``reversed[k]`` if end-first."""

    index: NDArray[np.intp]
    reversed: NDArray[np.bool_]

    def apply(self, strokes: Sequence[ArrayLike]) -> list[NDArray[np.float64]]:
        """The strokes in this order, reversed where flagged (new arrays)."""
        out = []
        for i, r in zip(self.index.tolist(), self.reversed.tolist(), strict=True):
            s = np.asarray(strokes[i], dtype=np.float64)
            out.append(s[::-1].copy() if r else s.copy())
        return out


def _endpoints(strokes: Sequence[ArrayLike]) -> NDArray[np.float64]:
    """``(2n, 2)`` array: row 2k is stroke k's first point, row 2k+1 its last."""
    P = np.empty((2 * len(strokes), 2))
    for k, s in enumerate(strokes):
        a = np.asarray(s, dtype=np.float64)
        if a.ndim != 2 or a.shape[0] == 0 or a.shape[1] != 2:
            raise InvalidInputError(f"stroke {k} must be a non-empty (n, 2) array, got {a.shape}")
        P[2 * k] = a[0]
        P[2 * k + 1] = a[-1]
    return P


def pen_up_travel(strokes: Sequence[ArrayLike]) -> float:
    """Sum of distances from each stroke's last point to the next stroke's first point."""
    if len(strokes) < 2:
        return 0.0
    P = _endpoints(strokes)
    d = P[2:-1:2] - P[1:-2:2]
    return float(np.sum(np.hypot(d[:, 0], d[:, 1])))


def _travel_of(P: NDArray[np.float64], order: StrokeOrder) -> float:
    ent = 2 * order.index + order.reversed
    ext = 2 * order.index + 1 - order.reversed
    d = P[ent[1:]] - P[ext[:-1]]
    return float(np.sum(np.hypot(d[:, 0], d[:, 1])))


def greedy_order(strokes: Sequence[ArrayLike], start_point: ArrayLike = (0.0, 0.0)) -> StrokeOrder:
    """Nearest-end greedy order: from ``start_point`` go to the nearest free stroke end, draw
    that stroke to its other end, repeat. Uses a k-d tree, rebuilt on the remaining ends as
    they run out, so it is ~O(n log n) rather than the O(n^2) of comparing every pair."""
    n = len(strokes)
    P = _endpoints(strokes)
    if n == 0:
        return StrokeOrder(np.zeros(0, dtype=np.intp), np.zeros(0, dtype=bool))
    cKDTree = _cKDTree()
    used = np.zeros(n, dtype=bool)
    ids = np.arange(2 * n)  # endpoints in the tree
    tree = cKDTree(P)
    used_in_tree = 0  # endpoints in the tree whose stroke is already drawn
    index = np.empty(n, dtype=np.intp)
    rev = np.zeros(n, dtype=bool)
    cur = np.asarray(start_point, dtype=np.float64)
    for step in range(n):
        k = 8
        found = -1
        while found < 0:
            kk = min(k, len(ids))
            _, hits = tree.query(cur, k=kk)
            for h in np.atleast_1d(hits).tolist():
                e = int(ids[h])
                if not used[e >> 1]:
                    found = e
                    break
            if found >= 0:
                break
            if kk >= len(ids) or 2 * used_in_tree > len(ids):
                # Mostly drawn ends in the tree: rebuild it on the free ones (this happens
                # O(log n) times, as each rebuild halves the tree).
                ids = np.nonzero(np.repeat(~used, 2))[0]
                tree = cKDTree(P[ids])
                used_in_tree = 0
                k = 8
            else:
                k *= 4
        s = found >> 1
        used[s] = True
        used_in_tree += 2
        index[step] = s
        rev[step] = bool(found & 1)
        cur = P[found ^ 1]
    return StrokeOrder(index, rev)


class _Tour:
    """Mutable tour used by the local search: positions, flips and endpoint coordinates."""

    def __init__(self, P: NDArray[np.float64], order: StrokeOrder):
        self.X = P[:, 0].tolist()
        self.Y = P[:, 1].tolist()
        self.tour: list[int] = order.index.tolist()
        self.m = len(self.tour)
        self.flip = [0] * self.m
        self.pos = [0] * self.m
        for k, (s, r) in enumerate(zip(self.tour, order.reversed.tolist(), strict=True)):
            self.pos[s] = k
            self.flip[s] = int(r)
        #: When a list, every change is recorded so :meth:`undo` can revert it cheaply.
        self.log: list[tuple] | None = None

    def dist(self, a: int, b: int) -> float:
        if a < 0 or b < 0:
            return 0.0
        return math.hypot(self.X[a] - self.X[b], self.Y[a] - self.Y[b])

    def entry_at(self, k: int) -> int:
        """Entry endpoint of the stroke at position k, or -1 outside the tour."""
        if k < 0 or k >= self.m:
            return -1
        s = self.tour[k]
        return 2 * s + self.flip[s]

    def exit_at(self, k: int) -> int:
        if k < 0 or k >= self.m:
            return -1
        s = self.tour[k]
        return 2 * s + 1 - self.flip[s]

    def gain_reverse(self, i: int, j: int) -> float:
        """Travel saved by reversing positions i..j (inclusive)."""
        L = self.exit_at(i - 1)
        R = self.entry_at(j + 1)
        Ni = self.entry_at(i)
        Xj = self.exit_at(j)
        d = self.dist
        return d(L, Ni) + d(Xj, R) - d(L, Xj) - d(Ni, R)

    def reverse(self, i: int, j: int) -> None:
        if self.log is not None:
            self.log.append(("rev", i, j))
        tour, pos, flip = self.tour, self.pos, self.flip
        tour[i : j + 1] = tour[i : j + 1][::-1]
        for k in range(i, j + 1):
            s = tour[k]
            pos[s] = k
            flip[s] ^= 1

    def gain_move(self, i: int, j: int, p: int, rev: bool) -> float:
        """Travel saved by moving run i..j between positions p and p+1 (p outside i-1..j)."""
        d = self.dist
        Ni, Xj = self.entry_at(i), self.exit_at(j)
        Lx, Rn = self.exit_at(i - 1), self.entry_at(j + 1)
        P_, Q = self.exit_at(p), self.entry_at(p + 1)
        removed = d(Lx, Ni) + d(Xj, Rn) - d(Lx, Rn)
        added = d(P_, Xj) + d(Ni, Q) if rev else d(P_, Ni) + d(Xj, Q)
        return removed - (added - d(P_, Q))

    def move(self, i: int, j: int, p: int, rev: bool) -> None:
        if self.log is not None:
            self.log.append(("move", i, j, p, rev))
        tour = self.tour
        seg = tour[i : j + 1]
        if rev:
            seg = seg[::-1]
            for s in seg:
                self.flip[s] ^= 1
        if p > j:
            tour[i : p + 1] = tour[j + 1 : p + 1] + seg
            lo, hi = i, p
        else:
            tour[p + 1 : j + 1] = seg + tour[p + 1 : i]
            lo, hi = p + 1, j
        for k in range(lo, hi + 1):
            self.pos[tour[k]] = k

    def link(self, k: int) -> float:
        """Length of the pen-up move after position k (0 at the end of the tour)."""
        return self.dist(self.exit_at(k), self.entry_at(k + 1))

    def double_bridge(self, p1: int, p2: int, p3: int) -> float:
        """Swap runs [p1, p2) and [p2, p3) (A B C D -> A C B D); return the travel added."""
        d = self.dist
        old = self.link(p1 - 1) + self.link(p2 - 1) + self.link(p3 - 1)
        a_end, b_first, b_last = self.exit_at(p1 - 1), self.entry_at(p1), self.exit_at(p2 - 1)
        c_first, c_last, d_first = self.entry_at(p2), self.exit_at(p3 - 1), self.entry_at(p3)
        new = d(a_end, c_first) + d(c_last, b_first) + d(b_last, d_first)
        if self.log is not None:
            self.log.append(("db", p1, p2, p3))
        tour = self.tour
        tour[p1:p3] = tour[p2:p3] + tour[p1:p2]
        for k in range(p1, p3):
            self.pos[tour[k]] = k
        return new - old

    def undo(self, log: list[tuple]) -> None:
        """Revert the changes recorded in ``log`` (newest first), without recording them."""
        saved, self.log = self.log, None
        for op in reversed(log):
            if op[0] == "rev":
                self.reverse(op[1], op[2])
            elif op[0] == "move":
                _, i, j, p, rev = op
                n = j - i + 1
                if p > j:
                    self.move(p - n + 1, p, i - 1, rev)
                else:
                    self.move(p + 1, p + n, j, rev)
            else:
                _, p1, p2, p3 = op
                self.double_bridge(p1, p1 + (p3 - p2), p3)
        self.log = saved

    def snapshot(self) -> tuple[list[int], list[int]]:
        return self.tour[:], self.flip[:]

    def restore(self, snap: tuple[list[int], list[int]]) -> None:
        self.tour, self.flip = snap[0][:], snap[1][:]
        for k, s in enumerate(self.tour):
            self.pos[s] = k

    def cost(self) -> float:
        return sum(self.link(k) for k in range(self.m - 1))

    def order(self) -> StrokeOrder:
        idx = np.array(self.tour, dtype=np.intp)
        rev = np.array([self.flip[s] for s in self.tour], dtype=bool)
        return StrokeOrder(idx, rev)


def _neighbour_search(
    t: _Tour,
    nbrs: list[list[tuple[int, float]]],
    or_opt: bool,
    deadline: float,
    start: Sequence[int] | None = None,
) -> float:
    """Run neighbour-list 2-opt / Or-opt moves until none improves; return the travel saved.

    For each endpoint ``u`` of a queued stroke and each of its k nearest endpoints ``w``
    closer than ``u``'s current pen-up partner, it evaluates the 2-opt move adding the link
    u-w and the Or-opt moves that put the run of 1-3 strokes ending at ``u`` next to ``w``;
    the best improving one is applied and the strokes whose links changed are re-queued
    (don't-look bits). Only strokes in ``start`` (default: all) are queued at first.
    """
    m = t.m
    if start is None:
        queue = deque(range(m))
        inq = bytearray(b"\x01") * m
    else:
        queue = deque(dict.fromkeys(start))
        inq = bytearray(m)
        for x in queue:
            inq[x] = 1
    saved = 0.0
    X, Y = t.X, t.Y
    tour, pos, flip = t.tour, t.pos, t.flip
    hypot = math.hypot
    max_run = OR_OPT_MAX_RUN if or_opt else 0

    def d(e1: int, e2: int) -> float:
        if e1 < 0 or e2 < 0:
            return 0.0
        return hypot(X[e1] - X[e2], Y[e1] - Y[e2])

    def ent(k: int) -> int:
        if k < 0 or k >= m:
            return -1
        s_ = tour[k]
        return 2 * s_ + flip[s_]

    def ext(k: int) -> int:
        if k < 0 or k >= m:
            return -1
        s_ = tour[k]
        return 2 * s_ + 1 - flip[s_]

    checks = 0
    while queue:
        s = queue.popleft()
        inq[s] = 0
        checks += 1
        if checks % 256 == 0 and time.perf_counter() > deadline:
            break
        touched: tuple[int, ...] = ()
        for u in (2 * s, 2 * s + 1):
            a = pos[s]
            u_exit = (u & 1) != flip[s]
            v = ent(a + 1) if u_exit else ext(a - 1)
            if v < 0:
                continue
            duv = hypot(X[u] - X[v], Y[u] - Y[v])
            if duv <= _EPS:
                continue
            # Or-opt runs with u at their end: (i, j, removal gain, far endpoint of the run).
            runs = []
            for run in range(1, max_run + 1):
                if u_exit:
                    i, j = a - run + 1, a
                    if i < 0:
                        break
                    far = ent(i)
                    lx = ext(i - 1)
                    removed = d(lx, far) + duv - d(lx, v)
                else:
                    i, j = a, a + run - 1
                    if j >= m:
                        break
                    far = ext(j)
                    rn = ent(j + 1)
                    removed = duv + d(far, rn) - d(v, rn)
                if i == 0 and j == m - 1:
                    break
                runs.append((i, j, removed, far))
            best_gain = _EPS
            best: tuple | None = None
            for w, duw in nbrs[u]:
                if duw >= duv:
                    break
                ts = w >> 1
                if ts == s:
                    continue
                b = pos[ts]
                w_exit = (w & 1) != flip[ts]
                if w_exit == u_exit:
                    # 2-opt: replace links (u, v), (w, z) by (u, w), (v, z).
                    if u_exit:
                        z = ent(b + 1)
                        i, j = (a + 1, b) if a < b else (b + 1, a)
                    else:
                        z = ext(b - 1)
                        i, j = (a, b - 1) if a < b else (b, a - 1)
                    g = duv + d(w, z) - duw - d(v, z)
                    if g > best_gain and i <= j and j - i < MAX_MOVE_SPAN:
                        best_gain, best = g, ("rev", i, j)
                for i, j, removed, far in runs:
                    if u_exit:
                        if w_exit:  # reversed, after b: w -> u ... far -> q
                            p, rev = b, True
                            q = ent(b + 1)
                            added = duw + d(far, q) - d(w, q)
                        else:  # before b: p_ -> far ... u -> w
                            p, rev = b - 1, False
                            p_ = ext(b - 1)
                            added = d(p_, far) + duw - d(p_, w)
                    else:
                        if w_exit:  # after b: w -> u ... far -> q
                            p, rev = b, False
                            q = ent(b + 1)
                            added = duw + d(far, q) - d(w, q)
                        else:  # reversed, before b: p_ -> far ... u -> w
                            p, rev = b - 1, True
                            p_ = ext(b - 1)
                            added = d(p_, far) + duw - d(p_, w)
                    if i - 1 <= p <= j or abs(p - i) > MAX_MOVE_SPAN:
                        continue
                    g = removed - added
                    if g > best_gain:
                        best_gain, best = g, ("move", i, j, p, rev)
            if best is not None:
                if best[0] == "rev":
                    _, i, j = best
                    touched = tuple(tour[k] for k in (i - 1, i, j, j + 1) if 0 <= k < m)
                    t.reverse(i, j)
                else:
                    _, i, j, p, rev = best
                    ks = (i - 1, i, j, j + 1, p, p + 1)
                    touched = tuple(tour[k] for k in ks if 0 <= k < m)
                    t.move(i, j, p, rev)
                saved += best_gain
                break
        for x in touched:
            if not inq[x]:
                inq[x] = 1
                queue.append(x)
        if touched and not inq[s]:
            inq[s] = 1
            queue.append(s)
    return saved


def _full_two_opt(t: _Tour, deadline: float) -> bool:
    """One sweep of best-improvement 2-opt over all pairs (vectorised); True if improved.

    For each start position i, the gains of reversing i..j for every j are computed at once
    and the best one is applied, as in vpype's ``linesort --two-opt`` pass.
    """
    m = t.m
    if m < 2:
        return False
    P = np.array(t.X) + 1j * np.array(t.Y)
    N = P[[t.entry_at(k) for k in range(m)]]
    X = P[[t.exit_at(k) for k in range(m)]]
    ids = np.array(t.tour)
    fl = np.array([t.flip[s] for s in t.tour], dtype=np.int8)
    improved = False
    for i in range(m):
        if i % 64 == 0 and time.perf_counter() > deadline:
            break
        Ni = N[i]
        Xj = X[i:]
        g = np.zeros(m - i)
        R = N[i + 1 :]
        g[:-1] = np.abs(Xj[:-1] - R) - np.abs(Ni - R)
        if i > 0:
            L = X[i - 1]
            g += abs(L - Ni) - np.abs(L - Xj)
        k = int(np.argmax(g))
        if g[k] > _EPS:
            j = i + k
            N[i : j + 1], X[i : j + 1] = X[i : j + 1][::-1].copy(), N[i : j + 1][::-1].copy()
            ids[i : j + 1] = ids[i : j + 1][::-1].copy()
            fl[i : j + 1] = 1 - fl[i : j + 1][::-1]
            improved = True
    if improved:
        t.tour = ids.tolist()
        for k, (s, f) in enumerate(zip(t.tour, fl.tolist(), strict=True)):
            t.pos[s] = k
            t.flip[s] = f
    return improved


def improve_order(
    strokes: Sequence[ArrayLike],
    order: StrokeOrder,
    *,
    neighbours: int = DEFAULT_NEIGHBOURS,
    or_opt: bool = True,
    full_two_opt: bool = True,
    kicks: int | None = None,
    seed: int = 0,
    time_limit_s: float | None = None,
) -> StrokeOrder:
    """Local search from ``order``; never increases the travel.

    Descends to a local optimum of 2-opt with reversal and Or-opt, then runs ``kicks``
    rounds of iterated local search (a random local double-bridge, re-descent, kept only if
    the travel drops; default :data:`DEFAULT_KICKS_PER_STROKE` per stroke) from a seeded RNG,
    so the result is deterministic. ``time_limit_s`` bounds the whole search (the best order
    found so far is returned).
    """
    P = _endpoints(strokes)
    m = len(strokes)
    if m < 2:
        return order
    deadline = math.inf if time_limit_s is None else time.perf_counter() + time_limit_s
    cKDTree = _cKDTree()
    k = min(neighbours + 2, 2 * m)
    dist, hits = cKDTree(P).query(P, k=k)
    nbrs = [
        [(w, dw) for w, dw in zip(hrow, drow, strict=True) if w != u and (w >> 1) != (u >> 1)]
        for u, (hrow, drow) in enumerate(zip(hits.tolist(), dist.tolist(), strict=True))
    ]
    t = _Tour(P, order)
    start = _travel_of(P, order)

    def descend() -> None:
        while True:
            _neighbour_search(t, nbrs, or_opt, deadline)
            if not full_two_opt or time.perf_counter() > deadline:
                break
            if not _full_two_opt(t, deadline):
                break

    descend()
    if kicks is None:
        kicks = DEFAULT_KICKS_PER_STROKE * m
    if m >= 8 and kicks > 0:
        rng = np.random.default_rng(seed)
        cost = t.cost()
        span = min(KICK_MAX_RUN, (m - 1) // 3)
        draws = rng.integers(0, 1 << 30, size=(kicks, 3)).tolist()
        for it, (r1, r2, r3) in enumerate(draws):
            if it % 32 == 0 and time.perf_counter() > deadline:
                break
            l1 = 1 + r2 % span
            l2 = 1 + r3 % span
            p1 = 1 + r1 % (m - l1 - l2)
            p2, p3 = p1 + l1, p1 + l1 + l2
            touched = [t.tour[k] for k in (p1 - 1, p1, p2 - 1, p2, p3 - 1, p3) if k < m]
            t.log = []
            added = t.double_bridge(p1, p2, p3)
            saved = _neighbour_search(t, nbrs, or_opt, deadline, touched)
            if added - saved < -_EPS * max(1.0, cost):
                cost += added - saved
            else:
                t.undo(t.log)
            t.log = None
        if full_two_opt:
            descend()
    result = t.order()
    if _travel_of(P, result) > start + 1e-9 * max(1.0, start):  # pragma: no cover - safety net
        return order
    return result


def order_strokes(
    strokes: Sequence[ArrayLike],
    *,
    start_point: ArrayLike = (0.0, 0.0),
    improve: bool = True,
    time_limit_s: float | None = None,
) -> StrokeOrder:
    """Greedy nearest-end order from ``start_point``, then :func:`improve_order`."""
    order = greedy_order(strokes, start_point)
    if improve and len(strokes) > 1:
        order = improve_order(strokes, order, time_limit_s=time_limit_s)
    return order


def _is_closed(s: NDArray[np.float64], tol: float) -> bool:
    return len(s) >= 4 and float(np.hypot(*(s[0] - s[-1]))) <= tol


def _best_entry(
    s: NDArray[np.float64], prev: NDArray[np.float64] | None, nxt: NDArray[np.float64] | None
) -> NDArray[np.float64]:
    """Closed polyline ``s`` restarted at the point minimising |prev - p| + |p - nxt|.

    Candidates are its vertices and the feet of ``prev`` and ``nxt`` on each segment (a foot
    becomes a new vertex). Returns ``s`` itself when no candidate beats the current start.
    """
    a, b = s[:-1], s[1:]
    ab = b - a
    L2 = np.einsum("ij,ij->i", ab, ab)
    cands = [np.column_stack([np.arange(len(a)), np.zeros(len(a))])]
    for q in (prev, nxt):
        if q is None:
            continue
        t = np.clip(np.einsum("ij,ij->i", q - a, ab) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
        cands.append(np.column_stack([np.arange(len(a)), t]))
    c = np.vstack(cands)
    seg = c[:, 0].astype(np.intp)
    pts = a[seg] + c[:, 1:2] * ab[seg]
    cost = np.zeros(len(pts))
    for q in (prev, nxt):
        if q is not None:
            cost += np.hypot(*(pts - q).T)
    k = int(np.argmin(cost))
    cur = (0.0 if prev is None else float(np.hypot(*(s[0] - prev)))) + (
        0.0 if nxt is None else float(np.hypot(*(s[0] - nxt)))
    )
    if cost[k] >= cur - _EPS:
        return s
    i, t, p = int(seg[k]), float(c[k, 1]), pts[k]
    body = s[:-1]
    if t <= 0.0:
        rot = np.vstack([body[i:], body[:i]])
    elif t >= 1.0:
        rot = np.vstack([body[i + 1 :], body[: i + 1]])
    else:
        rot = np.vstack([p[None, :], body[i + 1 :], body[: i + 1]])
    return np.vstack([rot, rot[:1]])


def reloop_closed_strokes(
    strokes: Sequence[ArrayLike], closed_tol: float = 1e-6, passes: int = 2
) -> list[NDArray[np.float64]]:
    """Restart each closed stroke (first point = last within ``closed_tol``) where it is
    cheapest to enter and leave, given its neighbours in the drawing order.

    Drawing order and directions are kept; only where a closed loop begins changes, so the
    pen-up travel never increases. Units are those of the points.
    """
    out = [np.asarray(s, dtype=np.float64) for s in strokes]
    closed = [_is_closed(s, closed_tol) for s in out]
    for _ in range(passes):
        for k, s in enumerate(out):
            if not closed[k]:
                continue
            prev = out[k - 1][-1] if k > 0 else None
            nxt = out[k + 1][0] if k + 1 < len(out) else None
            if prev is None and nxt is None:
                continue
            out[k] = _best_entry(s, prev, nxt)
    return out
