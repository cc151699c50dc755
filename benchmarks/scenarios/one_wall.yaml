# The smallest world where plain descents of φ_T stall (issue #2's walls): one wall, 0.2 m thick, from the
# bottom of a 4 m x 3 m room up to y = 1.8 m, robot radius 0.1 m. The first region (the atlas's goal) lies low
# on the wall's left; from the far side the way to it goes up the wall's right face, over its tip and down.
#   python benchmarks/descent_atlas.py benchmarks/scenarios/one_wall.yaml --n 500 --steps 3000
# Measured 2026-12-24 (500 starts, seed 5, 3,000 steps of 2 cm; the tests' protocol): 45.8% reach "low",
# none of them from right of the wall (x > 2); "high", above the tip's height, 100%. Not changed by: p_i
# deeper outside (the wall lengthened outwards to y = -2 or -6), the purge support D = 0.3 or 1.2 m (default
# 0.8), the purge switch's profile (σ^3 as σ; σ^0.3: 0% reach either goal). The descents end 5-10 cm off the
# right face, in a valley whose floor rises towards the tip: the purge maps the face's whole neighbourhood
# into the star world's fan above the wall's 0.4 m base, where the star-world flow passes at 0.3-0.5 m; the
# face direction is compressed there by (1 - σ) ~ 0.1-0.3 against a stretch of ~3-5 across it (see
# tests/test_descent.py, plain descents). benchmarks/prespread_prototype.py, which slides the boundary apart
# round the wall's base before the purge, takes "low" to 100% (its notes: not exact yet, and goal-dependent).
# Later that day: most of that is the step, not the map. With h = 5 mm (12,000 steps: the same 60 m of path,
# 200 starts) the engine takes "low" 47.5% -> 100%, (1.5, 0.8) 46% -> 100%, (0.6, 1.2) 100%, but (0.4, 0.4),
# in the room's corner, 46% -> 47%. At 2 cm the descents 2-cycle where the valley along the right face turns
# round the tip's sharp corners (s = 0.99): a wall of s = 0.9 / 0.6 / 0.3 gives "low" 62.6 / 73.8 / 75.0% at
# 2 cm. benchmarks/scenarios/two_walls.yaml keeps failing at 5 mm (30%).
name: one_wall
description: 4 m x 3 m room with one 1.8 m wall from its bottom side (a diagnostic world for issue 2)
workspace: {center: [2.0, 1.5], size: [4.0, 3.0], theta: 0.0, s: 0.99}
robot_radius: 0.1
start: [3.0, 0.5, 3.141592653589793]
obstacles:
  - {center: [2.0, 0.7], size: [0.2, 2.2], theta: 0.0, s: 0.99}
regions:
  low: {center: [1.0, 0.5], radius: 0.1, theta: 0.0}
  high: {center: [1.0, 2.5], radius: 0.1, theta: 0.0}
task: "G F low & G F high"
