format: spot-vapor-world/1
name: hedge-wall
description: >-
  A rock wall and a bush hedge of the same height (1.1 m) meet on the straight line to the goal and close the site
  from edge to edge. Height cannot tell them apart; intensity can. The wall is solid, the hedge is pushed through.
bounds: {xmin: -4, ymin: -8, xmax: 22, ymax: 8}
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 18.0, y: 0.0, tolerance: 1.0}
time_limit_s: 120
seed: 503
objects:
  # The wall, from the site's lower edge to just past the straight line
  - {type: wall, x: 9.0, y: -3.85, length: 8.3, thickness: 0.5, height: 1.1, yaw: 1.5708}
  # The hedge, from the wall to the upper edge
  - {type: bush, x: 9.0, y: 0.95, radius: 0.6, height: 1.1}
  - {type: bush, x: 9.1, y: 1.95, radius: 0.6, height: 1.1}
  - {type: bush, x: 8.9, y: 2.95, radius: 0.6, height: 1.1}
  - {type: bush, x: 9.0, y: 3.95, radius: 0.6, height: 1.1}
  - {type: bush, x: 9.1, y: 4.95, radius: 0.6, height: 1.1}
  - {type: bush, x: 8.9, y: 5.95, radius: 0.6, height: 1.1}
  - {type: bush, x: 9.0, y: 6.95, radius: 0.6, height: 1.1}
  - {type: bush, x: 9.0, y: 7.8, radius: 0.5, height: 1.1}
  - {type: tree, x: 4.5, y: -2.0, radius: 0.3, height: 8}
  - {type: tree, x: 14.0, y: 2.0, radius: 0.25, height: 7}
patches:
  - {type: grass, polygon: [[1, -7], [21, -7], [21, 7], [1, 7]], density: 4, height: [0.3, 0.7]}
