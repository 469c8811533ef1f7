format: spot-vapor-world/1
name: grass-band
description: >-
  A band of dense tall grass (0.8-1.3 m, above the LiDAR's mount) across the whole site, from edge to edge, with a
  few trees in it. No way round: the grass bends and the robot walks through it, while the trees are solid.
bounds: {xmin: -4, ymin: -8, xmax: 22, ymax: 8}
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 18.0, y: 0.0, tolerance: 1.0}
time_limit_s: 120
seed: 502
objects:
  - {type: tree, x: 8.0, y: 0.6, radius: 0.25, height: 7}
  - {type: tree, x: 10.5, y: -1.2, radius: 0.3, height: 8}
  - {type: tree, x: 12.0, y: 2.5, radius: 0.25, height: 7}
  - {type: tree, x: 9.0, y: -4.0, radius: 0.3, height: 8}
patches:
  - {type: grass, polygon: [[-4, -8], [22, -8], [22, 8], [-4, 8]], density: 3, height: [0.2, 0.5]}
  - {type: grass, polygon: [[5, -8], [14, -8], [14, 8], [5, 8]], density: 14, height: [0.8, 1.3]}
