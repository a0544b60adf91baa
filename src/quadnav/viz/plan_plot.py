"""Figures of a planning result, like the paper's Figures 18-30 (matplotlib, Agg backend).

The map is drawn top-down with x to the right and y up (the body frame seen from above turned
by 90 degrees): elevation in grey, real obstacles black, unknown / out-of-view cells hatched
blue-grey, the inflated zone translucent red, optional clearance contours, the expanded cells,
the raw grid path, the RDP-simplified polyline and the Bezier curve.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadnav.types import BezierPath, CostMap, PlanResult

__all__ = ["plot_plan", "save_plan_png"]


def plot_plan(costmap: CostMap, result: PlanResult | None = None, simplified: np.ndarray | None = None,
              bezier: BezierPath | None = None, *, ax=None, title: str | None = None, show_expanded: bool = True,
              show_clearance: bool = False):
    """Draw a cost map and a plan on a matplotlib axes; returns the axes.

    Parameters
    ----------
    costmap : CostMap
    result : PlanResult, optional
        Raw path (``waypoints``), start/goal and, if recorded, the expanded cells.
    simplified : ndarray, shape (M, 2), optional
        RDP polyline [m].
    bezier : BezierPath, optional
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    if ax is None:
        _, ax = plt.subplots(figsize=(7, 7))
    nx, ny = costmap.shape
    r = costmap.resolution
    x0, y0 = costmap.origin
    extent = (x0, x0 + nx * r, y0, y0 + ny * r)
    elev = np.asarray(costmap.elevation, float)
    ax.imshow(elev.T, origin="lower", extent=extent, cmap="Greys", alpha=0.6, interpolation="nearest")
    unknown = np.zeros(costmap.shape, bool) if costmap.unknown is None else np.asarray(costmap.unknown)
    obstacle = np.asarray(costmap.lethal) & ~unknown
    inflated_only = np.asarray(costmap.inflated) & ~np.asarray(costmap.lethal)
    ax.imshow(np.ma.masked_where(~inflated_only.T, inflated_only.T), origin="lower", extent=extent,
              cmap=ListedColormap(["#e06666"]), alpha=0.45, interpolation="nearest")
    ax.imshow(np.ma.masked_where(~unknown.T, unknown.T), origin="lower", extent=extent,
              cmap=ListedColormap(["#9fb4c7"]), alpha=0.9, interpolation="nearest")
    ax.imshow(np.ma.masked_where(~obstacle.T, obstacle.T), origin="lower", extent=extent,
              cmap=ListedColormap(["black"]), interpolation="nearest")
    if show_clearance:
        xs = x0 + (np.arange(nx) + 0.5) * r
        ys = y0 + (np.arange(ny) + 0.5) * r
        ax.contour(xs, ys, np.asarray(costmap.clearance).T, levels=8, linewidths=0.5, cmap="viridis")
    if result is not None:
        if show_expanded and result.expanded is not None and len(result.expanded):
            exy = costmap.cell_to_xy(result.expanded)
            ax.scatter(exy[:, 0], exy[:, 1], s=2, c="#f0a020", alpha=0.45, linewidths=0, marker="s", label="expanded")
        if len(result.waypoints):
            w = result.waypoints
            ax.plot(w[:, 0], w[:, 1], "-", color="#1f77b4", lw=1.0, label="raw path")
            ax.plot(*w[0], "o", color="green", ms=7, label="start")
            ax.plot(*w[-1], "*", color="red", ms=11, label="goal")
    if simplified is not None and len(simplified):
        s = np.asarray(simplified)
        ax.plot(s[:, 0], s[:, 1], "--o", color="#ff7f0e", lw=1.2, ms=3, label="simplified (RDP)")
    if bezier is not None:
        c = bezier.sample(24)
        ax.plot(c[:, 0], c[:, 1], "-", color="#2ca02c", lw=2.2, label="Bezier curve")
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel(f"x [m] ({costmap.frame})")
    ax.set_ylabel(f"y [m] ({costmap.frame})")
    if title is None and result is not None:
        title = f"{result.mode}: {result.status}"
        if result.ok:
            title += f", {result.length_m:.2f} m, min clearance {result.min_clearance_m:.2f} m"
    if title:
        ax.set_title(title, fontsize=10)
    handles, _ = ax.get_legend_handles_labels()
    if handles:
        ax.legend(loc="best", fontsize=7, framealpha=0.8)
    return ax


def save_plan_png(path: str | Path, costmap: CostMap, result: PlanResult | None = None,
                  simplified: np.ndarray | None = None, bezier: BezierPath | None = None, **kwargs) -> Path:
    """Render :func:`plot_plan` to a PNG file (creates parent folders); returns the path."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7, 7))
    try:
        plot_plan(costmap, result, simplified, bezier, ax=ax, **kwargs)
        fig.tight_layout()
        fig.savefig(path, dpi=110)
    finally:
        plt.close(fig)
    return path
