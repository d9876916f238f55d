"""A run's two plots: the top view of the paths (the paper's Fig. 9 style) and the errors over time,
and the top view's pieces (the tank's walls, the field sources) for other figures.

Written atomically (``atomic_io``) with Matplotlib's Agg backend.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from eddy_drake.common import atomic_io, rotations
from eddy_drake.common.layouts import COMMAND_DIPOLE
from eddy_drake.runs import metrics
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.schema import Scenario


def _save_figure(fig, path, dpi) -> None:
    path = Path(path)
    with atomic_io.atomic_open(path, "wb") as handle:
        fig.savefig(handle, dpi=dpi, format=path.suffix.lstrip(".") or "png")


def draw_tank_walls(ax, tank, *, lw: float = 2.0, label: str | None = "tank wall") -> None:
    """The tank's walls seen from above (``tank``: the scenario's tank block), on axes in metres."""
    from matplotlib.patches import Rectangle

    ax.add_patch(
        Rectangle(
            (-tank.half_width_x, -tank.half_width_y),
            2 * tank.half_width_x,
            2 * tank.half_width_y,
            fill=False,
            lw=lw,
            color="0.3",
            label=label,
        )
    )


def draw_sources(
    ax, positions, *, size: float = 120, label: str = "field sources", numbered: bool = False
) -> None:
    """The field sources seen from above (``positions`` (n, 3), m), numbered if ``numbered``."""
    ax.scatter(
        positions[:, 0],
        positions[:, 1],
        marker="s",
        s=size,
        c="tab:orange",
        edgecolors="k",
        label=label,
        zorder=3,
    )
    if numbered:
        for k, p in enumerate(positions):
            ax.annotate(f"{k}", p[:2], textcoords="offset points", xytext=(8, 8))


def plot_trajectory(scenario: Scenario, logs, path, summary=None):
    """Top view (the paper's Fig. 9 style): sources, tank walls, desired and actual paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    layout = scenario_build.source_layout(scenario)
    fig, ax = plt.subplots(figsize=(6, 6))
    if scenario_build.is_planar(scenario):
        draw_tank_walls(ax, scenario.tank)
    draw_sources(ax, layout.positions, numbered=True)
    desired = logs["desired_state"]
    actual = logs["true_state"]
    ax.plot(desired[:, 0], desired[:, 1], "k--", lw=1.2, label="desired")
    ax.plot(actual[:, 0], actual[:, 1], "tab:blue", lw=1.5, label="actual")
    if len(actual):
        step = max(1, len(actual) // 25)
        heading = rotations.rotate(actual[::step, 3:7], np.array([1.0, 0.0, 0.0]))
        ax.quiver(
            actual[::step, 0],
            actual[::step, 1],
            heading[:, 0],
            heading[:, 1],
            color="tab:blue",
            scale=25,
            width=0.004,
            alpha=0.7,
        )
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    title = scenario.name
    if summary is not None:
        error = summary["mean_position_error_m"]
        title += (f"\nmean position error {1e3 * error:.1f} mm" if error is not None else "") + (
            "" if summary["completed"] else f"  (FAILED: {summary['failure_reason']})"
        )
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    _save_figure(fig, path, 120)
    plt.close(fig)


def plot_errors(logs, path):
    """Position and orientation error of the truth against the reference over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = logs["time"]
    actual = logs["true_state"]
    desired = logs["desired_state"]
    position_error = metrics.position_error(actual[:, 0:3], desired[:, 0:3])
    orientation_error = metrics.orientation_error_angle(actual[:, 3:7], desired[:, 3:7])
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    axes[0].plot(t, 1e3 * position_error)
    axes[0].set_ylabel("position error (mm)")
    axes[1].plot(t, np.degrees(orientation_error))
    axes[1].set_ylabel("orientation error (deg)")
    command = logs["command"]
    axes[2].plot(t, command[:, COMMAND_DIPOLE], lw=0.8)
    axes[2].set_ylabel("dipole m (A m$^2$)")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    _save_figure(fig, path, 110)
    plt.close(fig)
