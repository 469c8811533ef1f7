"""Top-down pictures of an episode: the world (sim/worldplot.py's drawing), the path so far and the robot's body.

``TopDownRenderer(world).frame(pose, path) -> (H, W, 3) uint8``. The world is drawn once; each frame restores that
picture and draws the path and the body on it (matplotlib's blitting), so a frame costs milliseconds, not the
world's thousands of stems again.
"""

from __future__ import annotations

import math

import numpy as np

BODY_LENGTH_M = 1.1       # Spot's body, as drawn
BODY_WIDTH_M = 0.5
WIDTH_IN = 6.0
DPI = 80


class TopDownRenderer:
    def __init__(self, world, plants=None):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.patches import Polygon

        from spot_vapor.sim.worldplot import draw_world

        b = world.bounds
        self.figure = Figure(figsize=(WIDTH_IN, max(2.0, WIDTH_IN * b.height / b.width)), dpi=DPI)
        self.canvas = FigureCanvasAgg(self.figure)
        self.axes = self.figure.add_axes((0.0, 0.0, 1.0, 1.0))
        draw_world(self.axes, world, plants, legend=False, title=False)
        self.axes.set_axis_off()
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.figure.bbox)
        self.path_line, = self.axes.plot([], [], color="#1f77b4", linewidth=1.5, zorder=9, animated=True)
        self.body = Polygon(np.zeros((4, 2)), closed=True, facecolor="#ffb000", edgecolor="black", linewidth=0.8,
                            zorder=10, animated=True)
        self.axes.add_patch(self.body)

    def frame(self, pose, path: np.ndarray) -> np.ndarray:
        """The picture with the body at ``pose`` (x, y, yaw; world frame, m and rad) and the polyline ``path``
        (T, 2) behind it: (H, W, 3) uint8 RGB."""
        x, y, yaw = (float(v) for v in pose)
        c, s = math.cos(yaw), math.sin(yaw)
        half = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * [BODY_LENGTH_M / 2, BODY_WIDTH_M / 2]
        self.body.set_xy(np.column_stack([x + c * half[:, 0] - s * half[:, 1], y + s * half[:, 0] + c * half[:, 1]]))
        path = np.asarray(path, dtype=np.float64).reshape(-1, 2)
        self.path_line.set_data(path[:, 0], path[:, 1])
        self.canvas.restore_region(self.background)
        self.axes.draw_artist(self.path_line)
        self.axes.draw_artist(self.body)
        return np.array(self.canvas.buffer_rgba())[:, :, :3]
