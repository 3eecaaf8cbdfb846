"""Strokes: tracing edge pixels into polylines, simplification, merging and filtering.

A stroke is an ``(n, 2)`` float64 array of points, drawn as one pen-down polyline. Tracing
works in pixel coordinates ``(x=col, y=row)``; simplification, merging and filtering take
their tolerances in the units of the points (mm once mapped to the paper).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl.tasks.draw._deps import ckdtree

__all__ = [
    "distance_to_strokes",
    "drop_short_strokes",
    "max_deviation",
    "merge_strokes",
    "polyline_length",
    "sample_strokes",
    "simplify_polyline",
    "simplify_strokes",
    "stroke_lengths",
    "trace_edges",
]

Stroke = NDArray[np.float64]

# Neighbour offsets (drow, dcol): 4-neighbours first so ties prefer straight steps.
_OFFSETS = ((-1, 0), (0, 1), (1, 0), (0, -1), (-1, 1), (1, 1), (1, -1), (-1, -1))


def polyline_length(points: ArrayLike) -> float:
    """Length of a polyline (sum of segment lengths), in the units of ``points``."""
    p = np.asarray(points, dtype=np.float64)
    if len(p) < 2:
        return 0.0
    return float(np.sum(np.hypot(*np.diff(p, axis=0).T)))


def trace_edges(edges: NDArray[np.bool_]) -> list[Stroke]:
    """Link the pixels of a thin (8-connected) edge map into polylines ``(n, 2)`` of (x, y) px.

    Walks start at curve ends (pixels with one neighbour), then at any pixel left; each walk
    follows the unvisited neighbour that best continues its direction, and on reaching the
    end of its pixels steps onto a touching pixel of an earlier stroke, so branches join
    junctions and closed curves close. Every edge pixel is in exactly one stroke (plus the
    joining points), so nothing is drawn twice. Single isolated pixels become 1-point strokes.
    """
    e = np.asarray(edges, dtype=bool)
    h, w = e.shape
    rows, cols = np.nonzero(e)
    n = rows.size
    if n == 0:
        return []
    idx = np.full((h + 2, w + 2), -1, dtype=np.int64)
    idx[rows + 1, cols + 1] = np.arange(n)
    nb = np.stack([idx[rows + 1 + dr, cols + 1 + dc] for dr, dc in _OFFSETS], axis=1)
    deg = (nb >= 0).sum(axis=1)
    nbl = [[int(m) for m in row if m >= 0] for row in nb.tolist()]
    xs = cols.tolist()
    ys = rows.tolist()
    visited = bytearray(n)

    def walk(start: int, exclude: set[int] | None) -> list[int]:
        path = [start]
        cur = start
        while True:
            best = -1
            best_score = -3.0
            if len(path) >= 2:
                ref = path[-3] if len(path) >= 3 else path[-2]
                norm = math.hypot(xs[cur] - xs[ref], ys[cur] - ys[ref]) or 1.0
                dx = (xs[cur] - xs[ref]) / norm
                dy = (ys[cur] - ys[ref]) / norm
            else:
                dx = dy = 0.0
            for m in nbl[cur]:
                if visited[m]:
                    continue
                ex, ey = xs[m] - xs[cur], ys[m] - ys[cur]
                score = (ex * dx + ey * dy) / math.hypot(ex, ey)
                if score > best_score + 1e-9:
                    best, best_score = m, score
            if best < 0:
                break
            visited[best] = 1
            path.append(best)
            cur = best
        # Join an earlier stroke (or close this one) through a touching visited pixel.
        recent = set(path[-3:])
        for m in nbl[cur]:
            if m not in recent and (exclude is None or m not in exclude):
                path.append(m)
                break
        return path

    strokes: list[Stroke] = []
    order = np.concatenate([np.nonzero(deg == 1)[0], np.nonzero(deg != 1)[0]]).tolist()
    for s in order:
        if visited[s]:
            continue
        visited[s] = 1
        fwd = walk(s, None)
        bwd = walk(s, set(fwd))
        path = bwd[::-1] + fwd[1:]
        strokes.append(np.array([[xs[i], ys[i]] for i in path], dtype=np.float64))
    return strokes


def simplify_polyline(points: ArrayLike, tolerance: float) -> Stroke:
    """Douglas-Peucker simplification keeping every input point within ``tolerance``.

    Distances are to the simplified *segments* (not their infinite lines), so the result's
    largest deviation from the input (see :func:`max_deviation`) is at most ``tolerance``
    (same units as ``points``). The first and last points are kept; closed curves stay closed.
    """
    return simplify_strokes([points], tolerance)[0]


def simplify_strokes(strokes: Sequence[ArrayLike], tolerance: float) -> list[Stroke]:
    """:func:`simplify_polyline` on every stroke, batched: each round of the Douglas-Peucker
    recursion splits every open interval of every stroke in one vectorised pass."""
    arrays = [np.asarray(s, dtype=np.float64).reshape(-1, 2) for s in strokes]
    if not arrays:
        return []
    if not tolerance > 0:
        return [a.copy() for a in arrays]
    lengths = np.array([len(a) for a in arrays])
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    P = np.concatenate(arrays, axis=0)
    keep = np.zeros(len(P), dtype=bool)
    nonempty = lengths > 0
    keep[offsets[:-1][nonempty]] = True
    keep[offsets[1:][nonempty] - 1] = True
    long_ = lengths > 2
    I = offsets[:-1][long_]
    J = offsets[1:][long_] - 1
    while len(I):
        counts = J - I - 1
        # interior point indices of every interval, and the interval each belongs to
        grp = np.repeat(np.arange(len(I)), counts)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        idx = np.arange(int(counts.sum())) - np.repeat(starts, counts) + np.repeat(I + 1, counts)
        a = P[I][grp]
        ab = (P[J] - P[I])[grp]
        ap = P[idx] - a
        L2 = np.einsum("ij,ij->i", ab, ab)
        t = np.clip(np.einsum("ij,ij->i", ap, ab) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
        r = ap - t[:, None] * ab
        d = np.hypot(r[:, 0], r[:, 1])
        dmax = np.maximum.reduceat(d, starts)
        first = np.minimum.reduceat(np.where(d == dmax[grp], idx, len(P)), starts)
        split = dmax > tolerance
        m = first[split]
        keep[m] = True
        I, J = np.concatenate([I[split], m]), np.concatenate([m, J[split]])
        wide = J - I > 1
        I, J = I[wide], J[wide]
    return [
        P[offsets[k] : offsets[k + 1]][keep[offsets[k] : offsets[k + 1]]]
        for k in range(len(arrays))
    ]


def max_deviation(original: ArrayLike, simplified: ArrayLike) -> float:
    """Largest distance from a point of ``original`` to the polyline ``simplified``."""
    p = np.asarray(original, dtype=np.float64)
    q = np.asarray(simplified, dtype=np.float64)
    if len(q) == 1:
        return float(np.max(np.hypot(*(p - q[0]).T)))
    a = q[:-1][None, :, :]
    ab = (q[1:] - q[:-1])[None, :, :]
    ap = p[:, None, :] - a
    L2 = np.einsum("...i,...i->...", ab, ab)
    t = np.clip(np.einsum("...i,...i->...", ap, ab) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    d = np.hypot(*(ap - t[..., None] * ab).transpose(2, 0, 1))
    return float(np.max(np.min(d, axis=1)))


def stroke_lengths(strokes: Sequence[ArrayLike]) -> NDArray[np.float64]:
    """Polyline length of every stroke (vectorised over all strokes), units of the points."""
    arrays = [np.asarray(s, dtype=np.float64).reshape(-1, 2) for s in strokes]
    if not arrays:
        return np.zeros(0)
    counts = np.array([len(a) for a in arrays])
    P = np.concatenate(arrays, axis=0)
    if len(P) < 2:
        return np.zeros(len(arrays))
    seg = np.hypot(*np.diff(P, axis=0).T)
    last = np.cumsum(counts) - 1  # index of each stroke's last point
    seg[last[last < len(seg)]] = 0.0  # the jump from a stroke's end to the next's start
    csum = np.concatenate([[0.0], np.cumsum(seg)])
    first = last - counts + 1
    return np.where(counts > 1, csum[np.maximum(last, 0)] - csum[np.maximum(first, 0)], 0.0)


def drop_short_strokes(strokes: Sequence[ArrayLike], min_length: float) -> list[Stroke]:
    """Strokes whose polyline length is at least ``min_length`` (units of the points)."""
    arrays = [np.asarray(s, dtype=np.float64) for s in strokes]
    keep = stroke_lengths(arrays) >= min_length
    return [a for a, k in zip(arrays, keep.tolist(), strict=True) if k]


def merge_strokes(strokes: Sequence[ArrayLike], tolerance: float) -> list[Stroke]:
    """Join strokes whose ends lie within ``tolerance`` of each other, reversing as needed.

    Pairs of free ends are joined nearest first; a chain whose two free ends meet is closed.
    Joined points closer than 1e-9 are deduplicated, otherwise the short gap becomes a drawn
    segment. Input strokes are ``(n, 2)`` arrays; units are those of the points.
    """
    arrays = [np.asarray(s, dtype=np.float64) for s in strokes]
    items = [a for a in arrays if len(a) > 0]
    n = len(items)
    if n == 0 or tolerance <= 0:
        return items
    cKDTree = ckdtree()
    ends = np.empty((2 * n, 2))
    for k, s in enumerate(items):
        ends[2 * k] = s[0]
        ends[2 * k + 1] = s[-1]
    pairs = cKDTree(ends).query_pairs(tolerance, output_type="ndarray")
    if len(pairs) == 0:
        return items
    dist = np.hypot(*(ends[pairs[:, 0]] - ends[pairs[:, 1]]).T)
    pairs = pairs[np.argsort(dist, kind="stable")]
    link = [-1] * (2 * n)
    parent = list(range(n))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for a, b in pairs.tolist():
        if link[a] >= 0 or link[b] >= 0:
            continue
        if (a >> 1) == (b >> 1) and len(items[a >> 1]) < 3:
            continue  # do not "close" a single segment onto itself
        ra, rb = find(a >> 1), find(b >> 1)
        if ra != rb:
            parent[ra] = rb
        link[a] = b
        link[b] = a

    used = bytearray(n)
    out: list[Stroke] = []

    def assemble(entry: int) -> Stroke:
        parts: list[Stroke] = []
        last: Stroke | None = None
        e = entry
        while True:
            k = e >> 1
            used[k] = 1
            s = items[k] if e % 2 == 0 else items[k][::-1]
            if last is not None and np.array_equal(last, s[0]):
                s = s[1:]
            if len(s):
                parts.append(s)
                last = s[-1]
            nxt = link[e ^ 1]
            if nxt < 0:
                break
            if nxt == entry:  # closed chain: come back to the first point
                first = parts[0][0]
                if last is not None and not np.array_equal(last, first):
                    parts.append(first[None, :])
                break
            e = nxt
        return np.concatenate(parts, axis=0)

    for e in range(2 * n):
        if link[e] < 0 and not used[e >> 1]:
            out.append(assemble(e))
    for k in range(n):
        if not used[k]:
            out.append(assemble(2 * k))
    return out


def sample_strokes(strokes: Sequence[ArrayLike], spacing: float) -> NDArray[np.float64]:
    """Points along every stroke at most ``spacing`` apart (vertices included), ``(k, 2)``."""
    if not spacing > 0:
        raise ValueError(f"spacing {spacing} must be positive")
    out = []
    for s in strokes:
        a = np.asarray(s, dtype=np.float64).reshape(-1, 2)
        if len(a) == 0:
            continue
        out.append(a[:1])
        if len(a) < 2:
            continue
        seg = np.diff(a, axis=0)
        n = np.maximum(1, np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / spacing)).astype(np.intp)
        k = np.repeat(np.arange(len(seg)), n)
        t = (np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n) + 1) / np.repeat(n, n)
        out.append(a[k] + t[:, None] * seg[k])
    return np.concatenate(out, axis=0) if out else np.zeros((0, 2))


def distance_to_strokes(
    points: ArrayLike, strokes: Sequence[ArrayLike], spacing: float = 0.02
) -> NDArray[np.float64]:
    """Distance from each point ``(n, 2)`` to the nearest stroke (same units, e.g. mm).

    The strokes are sampled every ``spacing`` and searched with a k-d tree, so each distance
    is within ``spacing / 2`` above the exact point-to-polyline distance. Use it to compare a
    recorded pen trace with the plan (the largest value is the path deviation).
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    samples = sample_strokes(strokes, spacing)
    if len(samples) == 0:
        raise ValueError("no strokes to measure against")
    d, _ = ckdtree()(samples).query(p)
    return np.asarray(d, dtype=np.float64)
