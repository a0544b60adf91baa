"""A height map as a PNG a person can read at a glance (matplotlib, Agg backend).

Elevation as a colour map (floor ~ 0), walls in black, unknown cells grey (hatched where
shadowed by an obstacle), ToF obstacles in magenta, the robot as a rectangle with its heading,
the camera's fields of view as wedges, and a 1 m scale bar. x (forward) points up in the
figure and y (left) points left, as seen from above.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from quadnav.types import HeightMap

__all__ = ["save_heightmap_png"]


def save_heightmap_png(hm: HeightMap, path: str | Path, *, pan_deg: Sequence[float] | None = None,
                       hfov_deg: float = 72.0, robot_size_m: tuple[float, float] = (0.30, 0.16),
                       title: str | None = None, vmax_m: float | None = None, dpi: int = 110) -> Path:
    """Render ``hm`` to ``path`` (PNG) and return the path.

    Parameters
    ----------
    hm : HeightMap
        Needs ``elevation``; uses ``walls``, ``unknown``, ``shadowed``, ``tof_obstacle`` if present.
    pan_deg : sequence of float, optional
        Pan angles of the views to draw as field-of-view wedges (default ``hm.meta["pan_deg"]``).
    hfov_deg : float
        Horizontal field of view of one view [deg].
    robot_size_m : (float, float)
        Body length and width [m] for the robot outline.
    title : str, optional
        Figure title.
    vmax_m : float, optional
        Top of the colour scale [m] (default: the 98th percentile of known heights, >= 5 cm).
    dpi : int
        Resolution.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle, Wedge

    e = np.asarray(hm["elevation"], dtype=np.float64)
    nx, ny = hm.shape
    res = hm.resolution
    x0, y0 = hm.origin
    # image rows = x descending (forward is up), columns = y descending (left is left)
    extent = (y0 + ny * res, y0, x0, x0 + nx * res)
    img = e[::-1, ::-1]
    known = np.isfinite(e)
    vmax = vmax_m if vmax_m is not None else max(0.05, float(np.percentile(e[known], 98)) if known.any() else 0.05)
    fig, ax = plt.subplots(figsize=(7.0, 6.2), dpi=dpi)
    ax.set_facecolor("#b0b0b0")  # unknown = grey background
    im = ax.imshow(img, extent=extent, origin="upper", cmap="viridis", vmin=min(-0.02, float(np.nanmin(e))
                   if known.any() else -0.02), vmax=vmax, interpolation="nearest")
    fig.colorbar(im, ax=ax, fraction=0.04, pad=0.02, label="height above floor [m]")

    def overlay(mask: np.ndarray, color: str, alpha: float = 1.0) -> None:
        if mask is None or not np.any(mask):
            return
        rgba = np.zeros(mask.shape + (4,))
        rgba[mask[::-1, ::-1]] = (*matplotlib.colors.to_rgb(color), alpha)
        ax.imshow(rgba, extent=extent, origin="upper", interpolation="nearest")

    if "shadowed" in hm:
        overlay(np.asarray(hm["shadowed"]), "#707070", 0.85)
    if "unknown" in hm:
        overlay(np.asarray(hm["unknown"]) & known & ~np.asarray(hm["shadowed"] if "shadowed" in hm else False),
                "#909090", 0.6)
    if "walls" in hm:
        overlay(np.asarray(hm["walls"]), "black")
    if "tof_obstacle" in hm:
        overlay(np.asarray(hm["tof_obstacle"]), "magenta")
    # robot at the body origin, heading +x (up in the figure)
    L, W = robot_size_m
    ax.add_patch(Rectangle((W / 2, -L / 2), -W, L, fill=False, ec="red", lw=1.5))
    ax.annotate("", xy=(0, L / 2 + 0.15), xytext=(0, 0), arrowprops={"arrowstyle": "->", "color": "red"})
    # fields of view: matplotlib angles are from the figure's +x axis (= body -y), counter-clockwise
    sx, sy = hm.sensor_xy
    pans = pan_deg if pan_deg is not None else hm.meta.get("pan_deg", [0.0])
    for p in pans:
        centre = 90.0 + float(p)  # body +x is figure up (90 deg); positive pan turns left
        ax.add_patch(Wedge((sy, sx), 2.5, centre - hfov_deg / 2, centre + hfov_deg / 2, fill=False,
                           ec="orange", lw=0.8, ls="--"))
    # 1 m scale bar in the lower right corner
    bx = y0 + 0.3 + 1.0
    by = x0 + 0.25
    ax.plot([bx, bx - 1.0], [by, by], color="white", lw=3, solid_capstyle="butt")
    ax.text(bx - 0.5, by + 0.08, "1 m", color="white", ha="center", va="bottom", fontsize=9)
    from matplotlib.lines import Line2D

    ax.legend(handles=[Line2D([], [], color="black", lw=6, label="wall"),
                       Line2D([], [], color="#707070", lw=6, label="shadowed"),
                       Line2D([], [], color="#b0b0b0", lw=6, label="never seen"),
                       Line2D([], [], color="magenta", lw=6, label="ToF obstacle"),
                       Line2D([], [], color="orange", ls="--", label="camera FOV"),
                       Line2D([], [], color="red", label="robot")],
              loc="upper right", fontsize=7, framealpha=0.8)
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_xlabel("y [m] (left is left)")
    ax.set_ylabel("x [m] (forward)")
    ax.set_aspect("equal")
    if title:
        ax.set_title(title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
