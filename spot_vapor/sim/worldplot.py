"""Draw a world (bounds, vegetation by type, start, goal) on a matplotlib axes, top view, metres.

``draw_world(ax, world)`` is the base layer of every picture: `spot-vapor world check --plot`, the control loop's
and the evaluation's trajectory plots draw on top of it. Use a non-interactive backend (Agg) for files.
"""

from __future__ import annotations

import math

from spot_vapor.sim.world import Plant, World, expand_world

# Colours by type; grass and vine stems are dots, the rest are drawn to scale.
COLOURS = {
    "grass": "#8fd16a",   # light green
    "bush": "#1f6b2a",    # dark green
    "vine": "#8e44ad",    # purple
    "tree": "#7b4a1e",    # brown
    "wall": "#7f7f7f",    # grey
    "rock": "#9a9a9a",    # grey
}
LABELS = {"grass": "grass", "bush": "bush", "vine": "vine", "tree": "tree", "wall": "wall / branch", "rock": "rock"}


def draw_world(ax, world: World, plants: list[Plant] | None = None, *, legend: bool = True, title: bool = True):
    """Draw ``world`` on ``ax``. ``plants`` is the expanded world (computed with expand_world when omitted).

    Returns ``ax``. Equal aspect; axes limits are the world bounds plus a small margin.
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Polygon, Rectangle

    if plants is None:
        plants = expand_world(world)
    b = world.bounds

    # Patch regions: faint fill, so sparse patches still read as regions.
    for patch in world.patches:
        colour = COLOURS[patch.type]
        if patch.circle is not None:
            cx, cy, r = patch.circle
            region = Circle((cx, cy), r)
        else:
            region = Polygon(patch.polygon, closed=True)
        # Stem and bush regions get a faint fill; tree/rock patches only an outline (their members are drawn).
        filled = patch.type in ("grass", "vine", "bush")
        region.set(facecolor=colour if filled else "none", alpha=0.10 if filled else 0.5, edgecolor=colour,
                   linestyle="--", linewidth=0.6, zorder=1)
        ax.add_patch(region)

    # Stems: dots (a 1 cm stem drawn to scale is invisible).
    for kind, size in (("grass", 2.0), ("vine", 3.0)):
        xs = [p.x for p in plants if p.type == kind]
        ys = [p.y for p in plants if p.type == kind]
        if xs:
            ax.scatter(xs, ys, s=size, c=COLOURS[kind], marker="o", linewidths=0, zorder=2)

    for p in plants:
        if p.type == "bush":
            ax.add_patch(Circle((p.x, p.y), p.radius, facecolor=COLOURS["bush"], edgecolor="#12401a",
                                alpha=0.55, linewidth=0.5, zorder=3))
        elif p.type == "tree":
            ax.add_patch(Circle((p.x, p.y), p.radius, facecolor=COLOURS["tree"], edgecolor="black",
                                linewidth=0.6, zorder=5))
        elif p.type == "rock":
            ax.add_patch(Circle((p.x, p.y), p.radius, facecolor=COLOURS["rock"], edgecolor="#404040",
                                linewidth=0.6, zorder=5))
        elif p.type == "wall":
            c, s = math.cos(p.yaw), math.sin(p.yaw)
            # Rectangle anchors at a corner: centre minus the rotated half extents.
            x0 = p.x - c * p.length / 2 + s * p.thickness / 2
            y0 = p.y - s * p.length / 2 - c * p.thickness / 2
            ax.add_patch(Rectangle((x0, y0), p.length, p.thickness, angle=math.degrees(p.yaw),
                                   facecolor=COLOURS["wall"], edgecolor="#404040", linewidth=0.6, zorder=5))

    ax.add_patch(Rectangle((b.xmin, b.ymin), b.width, b.height, fill=False, edgecolor="black", linewidth=1.2,
                           zorder=6))

    # Start: a dot with a heading arrow; goal: a star with its tolerance circle.
    sx, sy, yaw = world.start.x, world.start.y, world.start.yaw
    ax.plot([sx], [sy], marker="o", color="#1f77b4", markersize=7, zorder=8)
    ax.annotate("", xy=(sx + 1.0 * math.cos(yaw), sy + 1.0 * math.sin(yaw)), xytext=(sx, sy),
                arrowprops=dict(arrowstyle="->", color="#1f77b4", linewidth=1.5), zorder=8)
    gx, gy = world.goal.x, world.goal.y
    ax.add_patch(Circle((gx, gy), world.goal.tolerance, fill=False, edgecolor="#d62728", linestyle="--",
                        linewidth=1.2, zorder=8))
    ax.plot([gx], [gy], marker="*", color="#d62728", markersize=12, zorder=8)

    margin = 0.03 * max(b.width, b.height)
    ax.set_xlim(b.xmin - margin, b.xmax + margin)
    ax.set_ylim(b.ymin - margin, b.ymax + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title:
        ax.set_title(f"{world.name}: start-goal {world.start_goal_distance:.1f} m, limit {world.time_limit_s:g} s",
                     fontsize=10)

    if legend:
        present = {p.type for p in plants}
        handles = []
        for kind in ("grass", "vine"):
            if kind in present:
                handles.append(Line2D([], [], linestyle="", marker="o", markersize=4, color=COLOURS[kind],
                                      label=LABELS[kind]))
        for kind in ("bush", "tree", "wall", "rock"):
            if kind in present:
                marker = "s" if kind == "wall" else "o"
                handles.append(Line2D([], [], linestyle="", marker=marker, markersize=8, color=COLOURS[kind],
                                      label=LABELS[kind]))
        handles.append(Line2D([], [], linestyle="", marker="o", color="#1f77b4", label="start"))
        handles.append(Line2D([], [], linestyle="--", marker="*", markersize=10, color="#d62728",
                              label=f"goal (±{world.goal.tolerance:g} m)"))
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, framealpha=0.9)
    return ax


def save_world_png(world: World, path, plants: list[Plant] | None = None, dpi: int = 120) -> None:
    """Write a PNG of ``world`` to ``path`` (Agg, atomic: temp file + rename)."""
    from spot_vapor.core.atomic import save_figure_atomic

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    b = world.bounds
    width = 9.0
    fig, ax = plt.subplots(figsize=(width, max(3.0, min(9.0, (width - 2.2) * b.height / b.width + 0.8))))
    try:
        draw_world(ax, world, plants)
        fig.tight_layout()
        save_figure_atomic(fig, path, dpi=dpi)
    finally:
        plt.close(fig)
