# The 7 m x 4 m office of the paper (Fig. 3), converted from the reference implementation's
# forest file. 22 rectangles: 8 free-standing obstacles (one tree of two) and 14 wall pieces that
# cross the outer boundary (the reference's workspace trees). htjax rebuilds the forest from overlaps.
name: office
description: 7 m x 4 m office of the paper, 22 rectangles, walls attached to the boundary
workspace: {center: [3.5, 2.0], size: [7.0, 4.0], theta: 0.0, s: 0.99}
robot_radius: 0.1
start: [3.2, 0.4, 3.141592653589793]
obstacles:
  - {center: [6.77, 1.1], size: [0.2, 0.2], theta: 0.0, s: 0.99}
  - {center: [1.99, 1.05], size: [0.2, 0.2], theta: 0.0, s: 0.0}
  - {center: [1.99, 1.65], size: [0.2, 0.2], theta: 0.0, s: 0.0}
  - {center: [3.13, 1.05], size: [0.2, 0.2], theta: 0.0, s: 0.0}
  - {center: [3.13, 1.65], size: [0.2, 0.2], theta: 0.0, s: 0.0}
  - {center: [2.56, 1.35], size: [0.5, 1.2], theta: 0.0, s: 0.99}
  - {center: [4.37, 2.3], size: [0.8, 0.2], theta: 0.5, s: 0.99}
  - {center: [4.4, 2.88], size: [0.2, 1.2], theta: 0.5, s: 0.99}
  # walls (cross the workspace boundary)
  - {center: [6.43, 2.2], size: [1.5, 0.2], theta: 0.0, s: 0.99}
  - {center: [5.7, 2.45], size: [0.2, 0.6], theta: 0.2, s: 0.99}
  - {center: [5.7, 3.85], size: [0.2, 0.6], theta: -0.2, s: 0.99}
  - {center: [5.45, 0.505], size: [0.2, 1.4], theta: 0.0, s: 0.99}
  - {center: [5.6, 1.1], size: [0.5, 0.2], theta: 0.0, s: 0.99}
  - {center: [3.95, 0.505], size: [0.2, 1.4], theta: 0.0, s: 0.99}
  - {center: [4.15, 1.1], size: [0.6, 0.2], theta: 0.0, s: 0.99}
  - {center: [1.6, 3.5], size: [0.2, 1.4], theta: 0.0, s: 0.99}
  - {center: [2.05, 2.9], size: [1.7, 0.2], theta: 0.0, s: 0.99}
  - {center: [2.8, 3.1], size: [0.2, 0.6], theta: 0.0, s: 0.99}
  - {center: [0.05, 2.9], size: [0.5, 0.2], theta: 0.0, s: 0.99}
  - {center: [0.4, 1.5], size: [1.2, 0.2], theta: 0.0, s: 0.99}
  - {center: [0.9, 1.7], size: [0.2, 0.6], theta: 0.0, s: 0.99}
  - {center: [1.0, 0.3], size: [0.2, 1.0], theta: 0.0, s: 0.99}
regions:
  p1: {center: [0.45, 0.55], radius: 0.2, theta: 1.5707963267948966}
  p2: {center: [0.75, 3.45], radius: 0.2, theta: 0.0}
  d1: {center: [6.3, 0.5], radius: 0.2, theta: 0.0}
  d2: {center: [6.4, 3.2], radius: 0.2, theta: 1.5707963267948966}
  d3: {center: [3.4, 3.45], radius: 0.2, theta: 3.141592653589793}
  u1: {center: [4.7, 0.5], radius: 0.2, theta: -1.5707963267948966}
task: "F((p1 | p2) & F d1) & F((p1 | p2) & F d2) & F((p1 | p2) & F d3)"
# paper §5.1: the urgent task u1 is requested at 78.6 s of the mission and must be served first
events:
  - {time: 78.6, task: "F u1"}
# 32 obstacle slots, as in hardware.yaml and in the missions' worlds (htjax.mission.default_capacity): the
# built-ins then have the same shapes, and share every compiled kernel
params: {capacity: 32}
# single-potential rollouts (htjax rollout: one goal pose, the fully known world) at K = 30 instead of the
# missions' N + 1 = 7. Measured 2026-12-23, 256 random starts (seed 0), 200 s, each region's goal pose,
# alpha = 1, 0 collisions: p1 / p2 / d1 / d2 / d3 / u1 reach 7.0 / 30.1 / 23.4 / 40.6 / 100 / 62.5% at K = 7,
# 73.4 / 96.5 / 92.2 / 98.0 / 100 / 99.6% at 12, 95.7 / 84.8 / 99.2 / 99.6 / 100 / 100% at 20,
# 96.5 / 91.8 / 100 / 99.6 / 100 / 100% at 30, 96.1 / 65.6 / 100 / 100 / 99.6 / 100% at 50.
# Their robot: the clearance barrier (gamma = 4 /s, 2 mm margin, with its face slide) and alpha = 0.95
# (htjax.controller). Measured 2026-12-23 as above at K = 30: 100% at every region, 0 collisions, the 5th
# percentile of the minimum clearance 2.1-6.3 mm (without the barrier, alpha = 1: 0.01 mm at d3); barrier
# with alpha = 1: 96.5 / 86.7 / 100 / 99.6 / 74.6 / 100%.
rollout:
  K: 30
  robot: {alignment: 0.95, barrier_rate: 4}
