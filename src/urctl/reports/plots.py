"""Plots of a run (matplotlib, ``urctl[report]``), written as PNG files."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from urctl.errors import OptionalDependencyError

__all__ = ["errors_figure", "joints_figure", "plot_errors", "plot_joints"]

JOINT_NAMES = ("shoulder pan", "shoulder lift", "elbow", "wrist 1", "wrist 2", "wrist 3")


def _plt() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise OptionalDependencyError("plots", "report", "matplotlib") from None
    return plt


def _concat(moves: list[Any]) -> dict[str, np.ndarray]:
    keys = ("t", "q_cmd", "q_meas", "position_error", "rotation_error")
    parts: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    for m in moves:
        a = m.log.arrays()
        for k in keys:
            parts[k].append(a[k])
    return {k: np.concatenate(v) if v else np.zeros((0,)) for k, v in parts.items()}


def _legends_outside(axes: tuple[Any, ...]) -> None:
    """Each axis's legend to the right of the plot, outside it, so it never covers a curve
    (constrained layout makes room for it)."""
    for ax in axes:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)


def _finish(axes: tuple[Any, Any], ylabels: tuple[str, str], title: str, grid: str) -> None:
    """Two stacked axes over robot time: their y labels, the title on top, the legends right
    of them and a grid (``grid``: ``"major"``, or ``"both"`` for log axes)."""
    for ax, ylabel in zip(axes, ylabels, strict=True):
        ax.set_ylabel(ylabel)
    axes[1].set_xlabel("robot time (s)")
    axes[0].set_title(title)
    _legends_outside(axes)
    for ax in axes:
        ax.grid(True, which=grid, alpha=0.3)


def _save(fig: Any, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` (PNG, 110 dpi) and close it."""
    fig.savefig(path, dpi=110)
    _plt().close(fig)
    return Path(path)


def errors_figure(
    moves: list[Any], title: str, tol_p: float, tol_r: float
) -> tuple[Any, tuple[Any, Any]]:
    """The figure of :func:`plot_errors` and its two axes (for tests and notebooks)."""
    plt = _plt()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(12, 6), sharex=True, constrained_layout=True)
    cmap = plt.get_cmap("tab10")
    for i, m in enumerate(moves):
        a = m.log.arrays()
        if len(a["t"]) == 0:
            continue
        c = cmap(i % 10)
        pe = np.maximum(a["position_error"] * 1000.0, 1e-6)
        re = np.maximum(a["rotation_error"], 1e-9)
        ax1.semilogy(a["t"], pe, color=c, lw=1.5, label=m.name)
        ax2.semilogy(a["t"], re, color=c, lw=1.5)
        for ax in (ax1, ax2):
            ax.axvspan(a["t"][0], a["t"][-1], color=c, alpha=0.06)
    ax1.axhline(tol_p * 1000, color="k", ls="--", lw=1, label=f"tolerance {tol_p * 1000:g} mm")
    ax2.axhline(tol_r, color="k", ls="--", lw=1, label=f"tolerance {tol_r:g}")
    _finish((ax1, ax2), ("position error (mm)", "rotation error ||R - R_goal||_F"), title, "both")
    return fig, (ax1, ax2)


def plot_errors(moves: list[Any], path: str | Path, title: str, tol_p: float, tol_r: float) -> Path:
    """Position (mm) and rotation error vs robot time, one colour band per waypoint; the
    legends sit right of the plots."""
    return _save(errors_figure(moves, title, tol_p, tol_r)[0], path)


def joints_figure(
    moves: list[Any], title: str, qd_max: np.ndarray, speed_fraction: float
) -> tuple[Any, tuple[Any, Any]]:
    """The figure of :func:`plot_joints` and its two axes (for tests and notebooks)."""
    plt = _plt()
    d = _concat(moves)
    t = d["t"]
    q = d["q_meas"].reshape(-1, 6)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(12, 6.5), sharex=True, constrained_layout=True)
    cmap = plt.get_cmap("tab10")
    if len(t) > 1:
        dt = np.diff(t)
        dt[dt <= 0] = np.nan
        qd = np.diff(q, axis=0) / dt[:, None]
        for j in range(6):
            ax1.plot(t, q[:, j], color=cmap(j), lw=1.4, label=JOINT_NAMES[j])
            ax2.plot(t[1:], qd[:, j], color=cmap(j), lw=1.0)
    lim = float(np.min(qd_max))
    # labelled in the axis's unit (rad/s), degrees in brackets
    ax2.axhline(
        lim,
        color="r",
        ls="--",
        lw=1,
        label=f"joint speed limit {lim:.2f} rad/s ({np.degrees(lim):.0f} deg/s)",
    )
    ax2.axhline(-lim, color="r", ls="--", lw=1)
    ax2.axhline(
        lim * speed_fraction,
        color="orange",
        ls=":",
        lw=1,
        label=f"limit x speed fraction {speed_fraction:g}: {lim * speed_fraction:.2f} rad/s",
    )
    ax2.axhline(-lim * speed_fraction, color="orange", ls=":", lw=1)
    _finish((ax1, ax2), ("joint angle (rad)", "joint speed (rad/s)"), title, "major")
    return fig, (ax1, ax2)


def plot_joints(
    moves: list[Any], path: str | Path, title: str, qd_max: np.ndarray, speed_fraction: float
) -> Path:
    """Joint angles and speeds vs robot time, with the speed limits (in rad/s, the axis's
    unit); the legends sit right of the plots."""
    return _save(joints_figure(moves, title, qd_max, speed_fraction)[0], path)
