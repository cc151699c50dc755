# 5.2 m x 5.2 m lab of the paper's hardware experiment: 4 independent obstacles and two trees of two
# overlapping ones; robot radius 0.2 m.
name: hardware
description: 5.2 m x 5.2 m lab, 4 independent and 4 overlapping obstacles, robot radius 0.2 m
workspace: {center: [2.6, 2.6], size: [5.2, 5.2], theta: 0.0, s: 0.99}
robot_radius: 0.2
start: [0.6, 0.6, 0.0]
obstacles:
  - {center: [1.3, 3.9], size: [0.5, 0.5], theta: 0.0, s: 0.9}
  - {center: [3.9, 3.9], size: [0.6, 0.4], theta: 0.3, s: 0.9}
  - {center: [1.2, 1.8], size: [0.4, 0.4], theta: 0.0, s: 0.5}
  - {center: [4.2, 1.5], size: [0.5, 0.5], theta: 0.0, s: 0.9}
  - {center: [2.6, 2.6], size: [1.0, 0.3], theta: 0.0, s: 0.95}
  - {center: [2.95, 2.95], size: [0.3, 0.7], theta: 0.0, s: 0.95}
  - {center: [2.8, 1.0], size: [0.3, 0.8], theta: 0.0, s: 0.95}
  - {center: [2.5, 1.3], size: [0.6, 0.25], theta: 0.0, s: 0.95}
regions:
  p1: {center: [0.6, 4.6], radius: 0.2, theta: 1.5707963267948966}
  d1: {center: [4.6, 4.6], radius: 0.2, theta: 0.0}
  d2: {center: [4.6, 0.5], radius: 0.2, theta: -1.5707963267948966}
  d3: {center: [2.2, 4.2], radius: 0.2, theta: 3.141592653589793}
task: "F(p1 & F d1) & F(p1 & F d2) & F(p1 & F d3)"
# ρ₀ = 3 × the workspace's largest ray: goals sit near the boundary here, and plain descents reach them
# from 97-100% of starts instead of 25-66% at the default 1.05. With ρ₀ that large the star→sphere map folds
# at the default λ = 10 in mm-thin layers next to obstacle faces (82 of 123k samples, goals p1 and d2, most
# within 1 cm of the obstacles at (4.2, 1.5) and (1.3, 3.9)); λ = 20 removes the folds (0 of 123k) and keeps
# 97.0/99.0/98.3/99.7% of plain descents to p1/d1/d2/d3 (tests/test_transforms.py samples near the faces).
# capacity 32: the slots of office and cluttered too, so the three share every compiled kernel.
params: {rho0_factor: 3.0, lambda: 20.0, capacity: 32}
