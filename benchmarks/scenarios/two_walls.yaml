# A diagnostic world for issue 2 where plain descents of φ_T stall whatever the step: two 1.8 m walls, 0.2 m
# thick, one up from the bottom of a 6 m x 3 m room at x = 2, one down from its top at x = 4 (neither radial
# about the room's centre), robot radius 0.1 m.
#   python benchmarks/descent_atlas.py benchmarks/scenarios/two_walls.yaml --h 0.02 0.005 --steps 12000
# Measured 2026-12-24 (200 starts, seed 5, 60 m of path each): "low" 30.0% at h = 2 cm (3,000 steps) and
# 30.0% at h = 5 mm (12,000 steps); "far" 31.0% and 31.0%. The failures climb the first wall's right face and
# stall 3-5 cm off it at y = 1.35-1.8 m, or at its tip's left corner: the purge squeezes each face into the
# wall's 0.4 m base arc (one_wall's 2 cm failures were, by contrast, mostly the step: see its notes).
# Measured later that day (60 starts, 6,000 steps of 5 mm: 20% reach "low"): the ends are not minima. |∇φ| is
# 0.3-2.1 there and φ falls by 0.4-3e-3 within 2 mm, up the face; restarted with h = 0.5 mm they creep
# 0.10-0.25 m in 6,000 steps (none reaches). The chain's Jacobian there has singular values 88-240 and
# 0.11-0.23; by stage: purge 2.1-3.8 and 0.03-0.08, star->sphere 5-6 and 1.0, sphere->point 1 and 1, Psi 8-10
# and 2.8-3.2.
# Recentred (World.build(recentre=True), htjax.fields.model_alpha: the bounded point world's disk moved by
# the Moebius map that takes the goal to its centre), 100 starts, 3,000 steps of 2 cm: low / far 27 / 28% ->
# 100 / 100%; descent_atlas.py --recentre both draws both.
name: two_walls
description: 6 m x 3 m room, one 1.8 m wall up from the bottom and one down from the top (issue 2 diagnostic)
workspace: {center: [3.0, 1.5], size: [6.0, 3.0], theta: 0.0, s: 0.99}
robot_radius: 0.1
start: [5.0, 0.5, 0.0]
obstacles:
  - {center: [2.0, 0.7], size: [0.2, 2.2], theta: 0.0, s: 0.99}
  - {center: [4.0, 2.3], size: [0.2, 2.2], theta: 0.0, s: 0.99}
regions:
  low: {center: [1.0, 0.5], radius: 0.1, theta: 0.0}
  far: {center: [5.3, 2.6], radius: 0.1, theta: 0.0}
task: "G F low & G F far"
