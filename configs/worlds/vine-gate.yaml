format: spot-vapor-world/1
name: vine-gate
description: >-
  A rock wall across the whole site with one 3 m gate between two trees, and the gate full of vines. The only way
  to the goal leads through the vines: straight or sideways motion gets through them, turning inside them entraps.
bounds: {xmin: -4, ymin: -8, xmax: 22, ymax: 8}
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 18.0, y: 0.0, tolerance: 1.0}
time_limit_s: 120
seed: 501
objects:
  # The wall, from the site's edge to the gate posts on both sides
  - {type: wall, x: 9.0, y: -4.95, length: 6.1, thickness: 0.5, height: 1.4, yaw: 1.5708}
  - {type: wall, x: 9.0, y: 4.95, length: 6.1, thickness: 0.5, height: 1.4, yaw: 1.5708}
  # The gate posts and the rocks before them
  - {type: tree, x: 9.0, y: -1.75, radius: 0.3, height: 8}
  - {type: tree, x: 9.0, y: 1.75, radius: 0.3, height: 7}
  - {type: rock, x: 7.6, y: -2.6, radius: 0.5, height: 0.6}
  - {type: rock, x: 7.4, y: 2.9, radius: 0.6, height: 0.7}
  - {type: tree, x: 4.0, y: 3.5, radius: 0.25, height: 7}
  - {type: tree, x: 14.0, y: -2.5, radius: 0.3, height: 8}
patches:
  - {type: grass, polygon: [[1, -7], [21, -7], [21, 7], [1, 7]], density: 4, height: [0.3, 0.7]}
  # The vines fill the gate and spill out on both sides of the wall
  - {type: vine, polygon: [[7.0, -1.45], [11.0, -1.45], [11.0, 1.45], [7.0, 1.45]], density: 8, height: [0.3, 0.8]}
  - {type: vine, circle: {x: 11.5, y: 0.0, radius: 1.3}, density: 6, height: [0.3, 0.8]}
