"""The figures' shared pieces: the Agg backend, writing a figure, the tank seen from above (its
walls, as a run's own plot draws them in ``eddy_drake.runs.plots``, where the object touches
them, the axes in metres)."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt

from eddy_drake.runs import plots

__all__ = [
    "ERROR_PANELS",
    "draw_tank",
    "error_panels",
    "plt",
    "point_handle",
    "save_figure",
    "tank_axes",
    "trials_range",
]

#: A trial record's two tracking errors: (key, scale to the plotted unit, axis label).
ERROR_PANELS = (
    ("mean_position_error_m", 1e3, "mean position error (mm)"),
    ("mean_orientation_error_rad", np.degrees(1.0), "mean orientation error (deg)"),
)


def save_figure(fig, path: Path, dpi: int = 120, tight: bool = True) -> Path:
    """Lays ``fig`` out (``tight``), writes it to ``path`` and closes it."""
    if tight:
        fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return Path(path)


def draw_tank(ax, tank, *, lw: float = 2.0, contact_label: str | None = None) -> None:
    """The tank's walls and, dotted, the wall contact: where the object's centre touches a wall
    (the walls less the object's clearance)."""
    plots.draw_tank_walls(ax, tank, lw=lw, label=None)
    lx, ly = tank.half_width_x - tank.object_clearance, tank.half_width_y - tank.object_clearance
    ax.add_patch(
        plt.Rectangle(
            (-lx, -ly),
            2 * lx,
            2 * ly,
            fill=False,
            lw=0.8,
            ls=":",
            color="tab:red",
            label=contact_label,
        )
    )


def tank_axes(ax, limit: float = 0.16) -> None:
    """Equal axes over +-``limit`` m in x and y: the tank seen from above."""
    ax.set_aspect("equal")
    ax.set_xlim(-limit, limit)
    ax.set_ylim(-limit, limit)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def trials_range(
    ax, x, trials, key, scale=1.0, colour="tab:blue", wall="tab:red", bar=None, **points
) -> np.ndarray:
    """At ``x``: ``key`` of every trial (times ``scale``) as a point, ``wall`` for a trial that hit
    a wall, over a bar (colour ``bar``, default ``colour``) spanning their range; the values."""
    values = np.array([t[key] for t in trials]) * scale
    if values.size:
        failed = np.array([not t["completed"] for t in trials])
        ax.vlines(x, values.min(), values.max(), color=bar or colour, lw=2)
        ax.scatter(np.full(values.size, x), values, c=np.where(failed, wall, colour), **points)
    return values


def error_panels(axes, ticks: list[str], draw, **ticklabels) -> None:
    """One of ``ERROR_PANELS`` per axis of ``axes``, on a log scale over the categories ``ticks``
    (their labels drawn with ``ticklabels``, e.g. rotation): ``draw(ax, key, scale)`` puts each
    category's trials at x = 0, 1, ..."""
    for ax, (key, scale, label) in zip(axes, ERROR_PANELS, strict=True):
        draw(ax, key, scale)
        ax.set_xticks(range(len(ticks)))
        ax.set_xticklabels(ticks, ha="right", **ticklabels)
        ax.set_ylabel(label)
        ax.set_yscale("log")
        ax.grid(alpha=0.3, which="both")


def point_handle(colour, label: str, marker: str = "o"):
    """A legend entry: one marker of ``colour``."""
    return plt.Line2D([], [], marker=marker, ls="", color=colour, label=label)
