"""Trajectory picture of one trial: the world map (vegetation by type, start, goal) with the path coloured by the
planner's mode each tick (holonomic / non-holonomic / end-to-end policy / recovery / safety stop), and the route
planner's last route (dashed). PNG, written atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from spot_vapor.core.atomic import save_figure_atomic

MODE_COLOURS = {"nonholonomic": "#1f77b4", "holonomic": "#ff7f0e", "policy": "#d62728", "recovery": "#9467bd",
                "stopped": "#7f7f7f"}
MODE_LABELS = {"nonholonomic": "non-holonomic (vx, wz)", "holonomic": "holonomic (vx, vy)",
               "policy": "policy action", "recovery": "recovery (stuck)", "stopped": "safety stop"}


def plot_trajectory(path: str | Path, result, world=None, plants=None) -> Path:
    """Draw ``result`` (a TrialResult) over ``world`` (optional) into PNG ``path``; returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    path = Path(path)
    fig, ax = plt.subplots(figsize=(8, 6), dpi=110)
    try:
        if world is not None:
            from spot_vapor.sim.worldplot import draw_world

            draw_world(ax, world, plants, legend=True, title=False)
        xy = np.asarray(result.trajectory, dtype=float).reshape(-1, 2)
        modes = list(result.modes) + [result.modes[-1] if result.modes else "stopped"] * (len(xy) - len(result.modes))
        if len(xy) >= 2:
            segments = np.stack([xy[:-1], xy[1:]], axis=1)
            colours = [MODE_COLOURS.get(m, "k") for m in modes[: len(segments)]]
            ax.add_collection(LineCollection(segments, colors=colours, linewidths=2.2, zorder=6))
        route = np.asarray(getattr(result, "route", ()), dtype=float).reshape(-1, 2)
        if len(route) >= 2:
            ax.plot(route[:, 0], route[:, 1], linestyle="--", color="k", linewidth=1.0, alpha=0.6, zorder=5)
        if len(xy):
            ax.plot(*xy[0], marker="o", color="k", markersize=6, zorder=7)
            ax.plot(*xy[-1], marker="X", color="k", markersize=8, zorder=7)
        gx, gy = result.goal_xy
        if np.isfinite(gx) and world is None:
            ax.plot(gx, gy, marker="*", color="gold", markeredgecolor="k", markersize=14, zorder=7)
        if world is None:
            ax.set_aspect("equal")
            pts = np.vstack([xy, [[gx, gy]]]) if len(xy) else np.array([[gx, gy]])
            pts = pts[np.all(np.isfinite(pts), axis=1)]
            if len(pts):
                lo, hi = pts.min(axis=0) - 1.0, pts.max(axis=0) + 1.0
                ax.set_xlim(lo[0], hi[0])
                ax.set_ylim(lo[1], hi[1])
        used = [m for m in MODE_COLOURS if m in set(modes)]
        handles = [Line2D([], [], color=MODE_COLOURS[m], linewidth=2.2, label=MODE_LABELS[m]) for m in used]
        if len(route) >= 2:
            handles.append(Line2D([], [], linestyle="--", color="k", linewidth=1.0, alpha=0.6, label="last route"))
        if handles:  # a second legend as an extra artist, so the world's legend (ax.legend) stays
            from matplotlib.legend import Legend

            ax.add_artist(Legend(ax, handles, [h.get_label() for h in handles], loc="lower right", fontsize=8,
                                 title="planner mode", title_fontsize=8, framealpha=0.9))
        where = f"{world.name}: " if world is not None else ""
        ax.set_title(f"{where}{result.scorer} — {result.outcome} in {result.time_s:.1f} s, "
                     f"path {result.path_length_m:.1f} m (x{result.normalized_path_length:.2f}), "
                     f"{result.mode_switches} mode switches", fontsize=9)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        save_figure_atomic(fig, path, bbox_inches="tight")
    finally:
        plt.close(fig)
    return path
