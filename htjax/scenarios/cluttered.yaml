# 5 m x 5 m, 20 overlapping squircles in 7 trees, forest depth 4
# (htjax.generate.random_forest(2, 20, 4, (5, 5), gap=0.3, inflate=0.1)).
name: cluttered
description: 5 m x 5 m, 20 overlapping squircles, forest depth 4
workspace: {center: [2.5, 2.5], size: [5.0, 5.0], theta: 0.0, s: 0.99}
robot_radius: 0.1
start: [0.4, 0.4, 0.0]
obstacles:
  - {center: [1.4511, 1.6134], size: [0.7071, 0.3460], theta: 0.6290, s: 0.857}
  - {center: [1.0880, 1.7770], size: [0.6512, 0.2346], theta: 2.8274, s: 0.835}
  - {center: [0.9174, 2.1507], size: [0.7659, 0.2442], theta: 1.6531, s: 0.551}
  - {center: [1.0664, 2.6288], size: [0.7480, 0.2860], theta: 1.3107, s: 0.699}
  - {center: [1.2904, 3.0471], size: [0.4315, 0.2708], theta: 1.0583, s: 0.908}
  - {center: [2.2826, 2.4494], size: [0.6101, 0.5520], theta: 2.7479, s: 0.868}
  - {center: [4.3795, 3.7521], size: [0.3064, 0.4483], theta: -3.0800, s: 0.905}
  - {center: [2.2340, 2.8836], size: [0.4668, 0.2345], theta: 1.7265, s: 0.966}
  - {center: [3.2535, 3.5262], size: [0.4326, 0.3059], theta: 2.4669, s: 0.969}
  - {center: [3.5479, 1.0931], size: [0.4502, 0.3282], theta: 1.6059, s: 0.678}
  - {center: [3.3116, 0.8337], size: [0.5692, 0.3406], theta: 3.9545, s: 0.899}
  - {center: [4.3312, 2.0573], size: [0.5615, 0.4625], theta: 3.1413, s: 0.650}
  - {center: [2.5504, 1.9165], size: [0.6859, 0.2385], theta: 5.1320, s: 0.513}
  - {center: [3.4524, 3.9126], size: [0.7252, 0.2523], theta: 0.9844, s: 0.626}
  - {center: [4.3737, 4.1268], size: [0.5244, 0.2118], theta: 1.7055, s: 0.580}
  - {center: [0.8260, 4.2483], size: [0.3084, 0.4265], theta: -0.1690, s: 0.642}
  - {center: [0.6903, 3.8632], size: [0.5817, 0.1720], theta: 4.3737, s: 0.831}
  - {center: [2.8382, 1.8589], size: [0.5374, 0.3373], theta: 5.8152, s: 0.599}
  - {center: [1.0829, 4.4881], size: [0.5488, 0.2587], theta: 0.4224, s: 0.504}
  - {center: [0.5429, 3.4824], size: [0.4803, 0.1657], theta: 4.5545, s: 0.695}
regions:
  d1: {center: [3.96, 4.59], radius: 0.2, theta: 0.0}
  d2: {center: [1.35, 4.02], radius: 0.2, theta: 0.0}
  d3: {center: [4.49, 0.51], radius: 0.2, theta: 0.0}
  d4: {center: [3.02, 2.44], radius: 0.2, theta: 0.0}
task: "G F d1 & G F d2 & G F d3 & G F d4"
# 32 obstacle slots, as in hardware.yaml and in the missions' worlds (htjax.mission.default_capacity): the
# built-ins then have the same shapes, and share every compiled kernel
params: {capacity: 32}
# single-potential rollouts (htjax rollout) at K = 20 instead of the missions' N + 1 = 8. Measured 2026-12-23,
# 256 random starts (seed 0), 200 s, each region's goal pose, the default robot, 0 collisions: d1 / d2 / d3 /
# d4 reach 100 / 94.1 / 100 / 64.5% at K = 8, 100 / 95.3 / 100 / 67.6% at 10, 100 / 100 / 100 / 64.8% at 20,
# 100 / 100 / 100 / 64.8% at 40 (d2's misses stalled in a notch of the tree on the left; d4's in the notch
# between obstacles 2.28, 2.45 and 2.55, 1.92, where the valley along the upper face ends). With the clearance
# barrier (alpha = 1, K = 8): 100 / 94.1 / 100 / 43.4%, so the robot stays the default.
rollout: {K: 20}
