format: spot-vapor-world/1
name: forest-undergrowth
description: >-
  A random forest with undergrowth: trees every few metres, bushes and vine tangles between them, grass under
  everything. Gaps between trunks are often filled with bushes or vines.
bounds: {xmin: -4, ymin: -9, xmax: 22, ymax: 9}
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 18.0, y: 0.0, tolerance: 1.0}
time_limit_s: 120
seed: 504
patches:
  - {type: grass, polygon: [[1, -8], [21, -8], [21, 8], [1, 8]], density: 6, height: [0.3, 0.9]}
  - {type: tree, polygon: [[2, -8], [16, -8], [16, 8], [2, 8]], density: 0.11, radius: [0.15, 0.35], height: [5, 9]}
  - {type: bush, polygon: [[2, -8], [16, -8], [16, 8], [2, 8]], density: 0.09, radius: [0.4, 0.9], height: [0.6, 1.2]}
  - {type: vine, circle: {x: 7.0, y: 1.0, radius: 1.6}, density: 6, height: [0.3, 0.8]}
  - {type: vine, circle: {x: 12.0, y: -1.5, radius: 1.8}, density: 6, height: [0.3, 0.8]}
