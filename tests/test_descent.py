"""A single minimum, two ways (SPEC §5): the descent in the model space reaches the goal from every start
(and the same flow pulled back to the workspace from most); plain normalised gradient descent in the
workspace from most starts."""

import functools

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import SCENARIOS, benchmark_module, free_samples, goal_of, known_gap

from htjax.descent import descend
from htjax.generate import random_forest
from htjax.world import World


def _reach_rate(sc, seed: int, n_steps: int, mode: str, n: int = 500, h: float = 0.02) -> float:
    """Fraction of n random free starts whose descent ends within 0.02 m of the scenario's first region."""
    g = goal_of(sc)
    starts = free_samples(sc.world, n, seed=seed)
    out = np.asarray(descend(sc.world, jnp.asarray(g), jnp.asarray(starts), n_steps=n_steps, h=h, mode=mode))
    return float(np.mean(np.linalg.norm(out - g, axis=1) < 0.02))


# Issue #2 (a), the topology check in its first form: each start is mapped through the chain and the point
# world's potential is followed there (``mode="point"``). Measured 2026-12-18 (seed 11, 500 starts,
# h = 0.05 of the distance to the nearest singular point): 100% in office, cluttered and hardware after 300
# steps (largest end error 8 mm), 100% with end errors below 1e-14 m after 1,000.
@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_model_space_descent_reaches_the_goal_from_every_start(scenarios, name):
    """Descent in the model space: from Φ_T(q₀) along −∇φ_P to P_G, mapped back to the workspace by
    Newton's method on Φ_T, ends within 0.02 m of the goal from all 500 starts."""
    rate = _reach_rate(scenarios[name], seed=11, n_steps=1000, mode="point", h=0.05)
    assert rate == 1.0, f"only {rate:.1%} of 500 starts reached the goal"


def test_model_space_descent_detects_a_potential_without_a_single_minimum(scenarios):
    """The check can fail: with K < N (SPEC §5 needs K > N) φ_P → −∞ at infinity, and the point-world
    descents that start on the far side of the obstacles escape to the workspace boundary (NaN ends)."""
    sc = scenarios["office"]
    n_stars = int(np.sum(np.asarray(sc.world.active) & (np.asarray(sc.world.parent) == -1)))
    bad = eqx.tree_at(lambda w: w.K, sc.world, jnp.asarray(n_stars - 2.0, dtype=sc.world.K.dtype))
    g = goal_of(sc)
    starts = free_samples(sc.world, 100, seed=11)
    out = np.asarray(descend(bad, jnp.asarray(g), jnp.asarray(starts), n_steps=300, h=0.05, mode="point"))
    reached = np.linalg.norm(out - g, axis=1) < 0.02
    assert 0 < reached.mean() < 0.9, f"{reached.mean():.0%} reached with K = N − 2"


# The pulled-back flow (``mode="model"``: steps of −J⁻¹ ∇φ_P in the workspace, the second form) takes the
# same paths through the ill-conditioned chain: a floor for regressions. Seed 11, 2,000 steps
# (2026-12-18): office 69.4% (the failures circulate round leaf 17 of the depth-3 wall tree 15 → 16 → 17,
# where J's singular values are 43–1e6 and 0.03–0.05), cluttered 99.8% (100% before the workspace switch's
# star product was squared; the one start left 2-cycles 1.5 cm off the depth-2 leaf 2), hardware 100%.
# 2026-12-21, with purge supports of uniform width (htjax.world.purge_supports): office 98.8%, cluttered 100%.
PULLBACK_FLOOR = {"office": 0.96, "cluttered": 0.99, "hardware": 1.0}


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_pulled_back_model_flow_in_builtin_scenarios(scenarios, name):
    """The pulled-back model-space flow in the workspace reaches the goal from at least its measured share."""
    rate = _reach_rate(scenarios[name], seed=11, n_steps=2000, mode="model")
    assert rate >= PULLBACK_FLOOR[name], f"{rate:.1%} of 500 starts reached the goal"


# Reach rates measured where issue #2's targets are not met: each test fails below its floor (a regression),
# xfails between floor and target, passes at the target (conftest.known_gap). The paper's purge switch (until
# 2026-12-17) gave: model 7.8% / 79.4%, plain 8.6% / 38.6%, random forests 94.5%.
# Plain descents, seed 5, 3,000 steps of 2 cm (2026-12-18): office 5.4% (stuck on wall faces and the
# boundary), cluttered 91.6% (92.2% before the workspace switch's star product was squared; 69.0% in 800
# steps, 93.6% in 8,000: most of its failures were slow, along the boundary). Tried 2026-12-19 for cluttered,
# same starts:
# K = 7.5 / 7.75 / 8 (default) / 8.5 / 8.75 / 9 / 9.5 / 10 / 12 / 16 / 24:
# 80.4 / 88.8 / 91.6 / 93.8 / 93.0 / 92.8 / 94.4 / 75.8 / 56.8 / 43.6 / 49.6% (no K reaches 95%);
# Ψ with the radial profile (ρ₀/(ρ₀ − ρ))^p, p = 0.5 / 0.8 / 1.25 / 2 / 3: 87.2 / 91.8 / 89.6 / 26.6 / 20.6%
# (office 5.4% at p = 2 and 3).
# 2026-12-21, purge supports of uniform width D_i (htjax.world.purge_supports) instead of {β_i < δ_i}:
# cluttered 91.6% → 96.0% (the target met; the floor guards it), office 5.4% (unchanged), hardware 100%.
# Tried 2026-12-21, same starts, not kept: office at K = 50 and 200: 5.4% and 5.4% (K does not help here);
# a Möbius automorphism of the bounded point world's disk, w ↦ (w − t a)/(1 − t ā w) with a the goal's image
# (t = 1 puts P_G at the centre, so the goal no longer sits near infinity), before Ψ: office / cluttered /
# hardware at t = 1: 21.6 / 41.2 / 97.4%; t = 0.85: 18.0 / 67.0%; t = 0.3 and 0.6: 5.4 / 92.4–92.6%.
# Walls lengthened outwards by 0.5 or 1.5 m (p_i deeper outside, so the purge squeezes a wall's faces into its
# base arc more evenly; free space unchanged): office 5.4% and 5.4%. The 473 failures end all over the office
# (φ 0.09–0.998), stuck: 100 more steps move them a median 3 µm. From 100 of those ends, 3,000 steps of 2 mm
# or of 0.2 mm move them a median 0.19–0.20 m with φ falling ~0.009, and none arrives: sub-mm valleys that
# descend slowly, not minima.
# Tried 2026-12-23, same starts, not kept: an angular equalisation of the bounded point world's boundary (a
# diffeomorphism (r, ϑ) ↦ (r, ϑ + (r/ρ₀)⁴ (h(ϑ) − ϑ)) before Ψ, h a mixture of Möbius boundary maps, Poisson
# kernels r = 0.98–0.99 at the angles of free-space boundary samples 1 cm apart; the walls' faces had crowded
# up to 13x the uniform angular density, 4x after): office 5.4%, unchanged. The failures are not near the
# outer circle: 92% of their ends lie inside some purge support (70% of the office's free space does), φ
# 0.15–0.85, and −∇φ points into the nearest obstacle at most of them (2-cycles across a valley parallel to
# a face, at t_i 0.03–1 of the support: all through it, not at its fringe).
# Measured 2026-12-23 (same 500 starts): office's 27 successes are exactly the starts inside the goal's room
# (x < 0.8, y < 1.3: 27 of its 28); no descent from outside enters it, at K = 7 (3,000 steps of 2 cm), K = 50
# (the same) or K = 50 with 12,000 steps of 5 mm. At K = 7 they stall in valleys ~4 cm wide along wall faces
# and the boundary whose floors descend towards the door: along the bottom wall's east face (x = 1.2 m) the
# floor lies 18 → 1.7 cm from the face from y = 0.15 to 0.9 and φ_P falls monotonically −1.53 → −2.21, then
# −2.44 over the tip; a 2 cm step 2-cycles across such a valley. At K = 50 the valleys are 0.6–2.7 cm wide
# (half-widths 3–13 mm) and the ends gather at wall tips and corners: −∇φ points into the tip's face at its
# corner by the door (0.80, 0.95), where the way into the room hugs the faces of the wall purged into the
# boundary (its whole perimeter maps next to its base arc, which lies next to the goal's room).
# Measured 2026-12-24 (same starts): every office goal is far from the target, not only p1: p1 / p2 / d1 /
# d2 / d3 / u1 5.4 / 9.2 / 8.0 / 7.0 / 56.4 / 15.2%. At K = 7 the star world's potential falls towards the
# workspace boundary almost everywhere: along x = 4.7, φ drops 0.993 → 0.813 from y = 2 to 5 cm off the
# bottom side, then rises (K = 12: its low 0.984 at 10 cm; K = 30: flat to 0.001). Descents go to the
# boundary and along it, into the walls' faces. ρ₀ = 3 × (λ = 20, as hardware): p1 / d3 5.4 / 56.4% (at
# K = 30: 7.2 / 61.2%). The smallest world that shows the walls' part is benchmarks/scenarios/one_wall.yaml
# (its notes: no descent from beyond the wall reaches a goal low on its other side). Tried there and in
# office, not kept: a boundary-sliding map of the star world after the purge, (ϑ, g) ↦ (ϑ + w(g) u(ϑ), g) in
# the workspace's polar gauge coordinates (w = 1 on the boundary, 0 below g₁; u of 48-96 harmonics equalises
# the boundary's length between the workspace and the star world, the walls' base arcs spread 10-13x):
# one_wall's goal at (0.4, 0.4) 45% → 99% (far side 0 → 99.6%) at g₁ = 0.6, but 73% at g₁ = 0.3 and 42% at
# 0.85, its goal "low" unchanged (the descents still end 10 cm off the face: the layer does not reach the
# fan's inside), office's p1 / d3 unchanged at K = 7 and at K = 15 and 30 (ends at the walls' faces and
# tips).
# Then (same day) benchmarks/prespread_prototype.py: the same spread applied before the purge (walls become
# tents in its coordinates, β_i read through Ξ⁻¹) takes one_wall's "low" 45.8% → 100% (500 starts), (0.4,
# 0.4) 46% → 100%, but (1.5, 0.8) by the wall's face 46% → 47.5%, two walls 31-33% → 44-46%, and it moves a
# piece of the workspace's boundary inside (the strict xfail below); office untried (its roots lie in the
# layer). A spread confined to the bottom side (boundary exact) leaves "low" at 47.5%: the gain is not the
# base's spread alone.
# Later (same day), the step: with h = 5 mm (12,000 steps, the same 60 m of path) one_wall's "low" reaches
# 100% with the engine (47.5% at 2 cm, 200 starts), and (1.5, 0.8) 100%, but (0.4, 0.4) stays at 47%:
# one_wall's 2 cm failures were mostly 2-cycles where the valley along a face turns round the tip's sharp
# (s = 0.99) corners, so the prototype's gain there does not show that a spread conditions the map better.
# Not so in office: p1 6.5% at 2 cm (200 starts), 6.5% at 5 mm (12,000 steps), 11.5% at 1 mm (30,000
# steps); nor in benchmarks/scenarios/two_walls.yaml (30% / 30%). Obstacles inflated with s = 0.9 (and
# 2.4-3.8 cm more, so that each still contains its Minkowski sum with the robot's disk): office p1 5.4%,
# d3 56.4% → 89.4% (s = 0.8: 77.0%).
# Recentred (World.build(recentre=True), htjax.fields.model_alpha; measured 2026-12-24, 200 starts): office p1
# / d3 23.5 / 36.5% with the Möbius map (K = 14: 41 / 63%, K = 50: 36 / 56%); a radial Ψ about the goal's
# image with a hyperbolic blow-up instead: p1 / p2 / d1 / d2 / d3 / u1 21.5 / 17 / 27.5 / 18 / 32.5 / 7.5%;
# office's 15 walls without its 6 stars p1 6.5% → 69% (5 mm: 96.5%), d3 95% → 95%; cluttered d1 97.5% → 39%.
# With 5 mm steps (12,000, 200 starts; 2026-12-24) recentring does more: p1 / d3 36.5 / 34% at K = 7, and p1 /
# p2 / d1 / d2 / d3 / u1 at K = 10 / 14 / 20 / 30: 39 / 37 / 68 / 61 / 63 / 85.5%, 86 / 39 / 77 / 55 / 60 /
# 97.5%, 88.5 / 29 / 82 / 42 / 64 / 90%, 76 / 32 / 70 / 42 / 63.5 / 85% (means 59 / 69 / 66 / 61%; not
# recentred, K = 7: p1 / d3 6.5 / 58.5%; recentred at 2 mm, K = 7: 37 / 44%). The failures at K = 14 end off
# the boundaries (free margin, min β, 0.28-0.63), where ∇φ ≠ 0 (0.6-2.4) and the Hessian has eigenvalues ~(-4,
# +1,000): valleys under 0.5 mm wide that 2,000 steps of 0.5 mm follow 2.5-5.5 cm and no further, about half
# of p2's 8 cm off the tip of wall 16 (3.07, 2.67); the point descent reaches the goal from every one of them.
# With the obstacles' corners rounder (s = 0.9, grown to hold the Minkowski sum) and K = 14 at 5 mm: 50 / 32 /
# 85 / 86.5 / 75 / 95%. Not kept: no setting reaches 95% for every goal, and recentring lowers the star worlds
# at 5 mm too: cluttered d1 95.5% → 63% (200 starts), the 20 random forests 98.0% → 90.7% (3,200 steps).
# Reproduce with benchmarks/descent_atlas.py office --recentre on --K 14 --h 0.005 --steps 12000 --region p1
# (its own 200 starts: 90% for p1). With it, a larger sphere world (rho0_factor 1.5 / 3: ρ₀ 5.54 / 11.07 m
# against 3.87) gives p2 39 / 11.5% and d2 62.5 / 53% (its starts).
# An upper bound, benchmarks/harmonic_oracle.py (2026-12-24; 200 starts, seed 5, 3,000 steps of 2 cm): a
# function harmonic in the workspace itself (v = 1 at the goal, 0 on every boundary, a 1 cm grid) takes the
# same plain descents to every goal of office, cluttered, hardware, one_wall and two_walls from 100% of the
# starts, where the engine reaches office p1 / p2 / d1 / d2 / d3 / u1 6.5 / 7.5 / 10.5 / 4 / 56 / 13.5%,
# cluttered d1-d4 97.5 / 96.5 / 82 / 57.5%, hardware 100%, one_wall 47.5 / 100%, two_walls 30 / 31%. So the
# 2 cm step is not what fails: the chain's anisotropy is (the oracle's own descents stalled on 13% of
# office's starts when it was solved for 1 − v, which rounds to 1 in the far rooms). The angle between −∇φ_T
# and the oracle's ∇v on office's free points (goal p1): median 116° (90th percentile 170°) at K = 7: the
# engine's flow runs towards the workspace boundary nearly everywhere; 42° at K = 50, 43° recentred. Tried
# the same day, not kept: the disk's Green functions in the bounded point world instead of Ψ, V = ln ρ(z,
# g)² − Σ c_i ln ρ(z, p_i)² − ε ln(1 − ρ(z, g)²) (ρ the pseudo-hyperbolic distance, so Möbius-invariant and
# with no star crowded against a circle; c_i = 1/K, or c_i = κ(1 − r_i)/(N(1 + r_i)) with r_i = ρ(p_i, g), κ
# = 0.5, so that the Poisson kernels keep the boundary repelling, SPEC §5's K > N in the disk): office p1
# 6.5% → 21% (K = 7), 38% (K = 150), 37.5% (Poisson weights; ε = 0.2 / 3: 35 / 38%; 5 mm: 42.5%), its angle
# median 28°, d3 56 → 56.5%; but cluttered d1 97.5% → 54% (Poisson), 63.5 / 55.5 / 40.5% (K = 8 / 30 / 150),
# angle median 66° → 28°: the angle is not the reach. Its failures 2-cycle 0.4 m from any obstacle (office
# (6.06, 1.36), (1.12, 2.17)), not at minima: valleys narrower than 2 cm that the purge's squeeze makes
# whatever the model's level sets.
# Mixed forms (200 starts), not kept: the paper's goal term with the disk-Green obstacle terms: office p1
# 6.5%, cluttered d1 83% (K = 30: 6.5 / 65%); the goal-frame goal term (ε = 2 / 3) with the paper's point
# charges: office 20 / 21.5%, cluttered 77.5 / 61%; recentred with Ψ's profile (ρ₀/(ρ₀ − ρ))^p, p = 0.5 /
# 0.25: office 12.5 / 12.5%, cluttered 40 / 43% (not recentred, office p1 6.5% at p = 1, 0.5 and 0.25);
# recentred with the slower blow-up m = 4 / 8: office 13 / 12.5%, cluttered 44 / 45%. What office's walls
# need, the goal at the disk's hyperbolic centre, is what cluttered's stars do not want.
# benchmarks/chain_conditioning.py (office p1): the purge and Ψ tilt the plain direction from the model flow
# by > 45° on 26% and 35% of the free points, star→sphere on 9%; the model flow itself runs at a median 96°
# from the oracle's direction (K = 50: 70°).
# Where this points: the oracle is harmonic in the workspace, and each radial construction tried (purge
# profiles, spreads, Ψ profiles, frames) moves the squeeze rather than removing it. A near-conformal wall
# map would remove it: in the wall's frame F(z) = √(z² + L²) takes the half-plane minus a slit onto the
# half-plane and the slit's faces onto a base 2L long (the thick wall becomes a low bump, which a radial
# purge flattens with a squeeze ~1). But F − z ~ L²/(2|z|) is 0.84 m at 1.5 m from one_wall's 1.8 m wall,
# where the room's sides must stay put, so a blend to the identity folds: it needs a global conformal map of
# the room (Schwarz–Christoffel for polygonal rooms), a change of design.
# 2026-12-25, that global map prototyped (benchmarks/conformal_walls_prototype.py, its notes): the room (the
# workspace minus the walls) fitted onto the unit disk by a rational "lightning" map (|ln|f|| ≤ 5.3e-6 on
# office's boundary samples, 7.6e-6 between them), the stars first mapped by the engine's maps with the walls'
# β in their switches. Office's 15 walls alone, the room's Green function: every goal from 100% of 200 starts
# (the engine's purge: p1 6.5%). With its stars, a disk potential (ln|u|² − (1/K) Σ ln ρ(u, p_i)² − ε ln(1 −
# |u|²)): p1 / p2 / d1 / d2 / d3 / u1 95 / 97 / 96 / 39 / 65 / 96% at ε = 1 (100 starts) and 99.5 / 54 / 61 /
# 99.5 / 99.5 / 60% at ε = 0.2 (200; the ε term, subharmonic, makes minima where the map crowds the room
# against the circle); ln(1 + B/A) − ε ln A (A, B the goal's and the stars' Green functions of the disk; no
# minimum but the goal, its notes) at ε = 0.03: 60 / 99 / 99 / 93 / 97 / 99% (p1's failures in the 2.1 cm gap
# between stars 5 and 3); the paper's Ψ after the map 9-30%. Not yet a diffeomorphism: the Riemann map crowds
# the far rooms (G = −ln|f| down to 1e-8 with z₀ at the centre, 1e-12 with z₀ at p1), so the fit's error moves
# their boundary, and 0.04% of the free cells map outside the disk. The walls' part of the gap is the radial
# purge's; what remains is the stars' (their collapse to points, and the purge of the tree 7 ← 6).
PLAIN_FLOOR = {"office": 0.045, "cluttered": 0.93}


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_plain_descent_in_builtin_scenarios(scenarios, name):
    """Plain normalised gradient descent (∇φ by autodiff) in the workspace: ≥ 95% of 500 starts reach the
    goal."""
    rate = _reach_rate(scenarios[name], seed=5, n_steps=3000, mode="plain")
    if name in PLAIN_FLOOR:
        known_gap(rate, PLAIN_FLOOR[name], 0.95, f"{name}: plain descents reaching the goal")
    assert rate >= 0.95, f"{rate:.1%} reached"


# The test above descends to each scenario's first region; the others, measured 2026-12-24 (100 starts, seed
# 5, 3,000 steps of 2 cm): office p2 / d1 / d2 / d3 / u1 9 / 9 / 4 / 55 / 17%, cluttered d2 / d3 / d4 95 / 77
# / 60% (d4 82% with the free-part supports below), hardware d1 / d2 / d3 100%.
# benchmarks/harmonic_oracle.py's workspace-harmonic function reaches every one of them from 100%. Floors: the
# measured rate less 4-7 points.
# Then, a leaf's support avoiding only the free part of the boundaries it keeps (the samples outside every
# obstacle not yet purged when the leaf is). It is sound: the support is convex and contains p_i, so a free
# point's segment to p_i leaves the union of obstacles through the leaf or its parent, and the purge moves it
# along that free segment only. cluttered's tiny supports grow (leaf 17 under its grandparent 5: 7 mm → 58 mm;
# leaf 16: 9.5 → 131 mm; leaf 2: 43 → 87 mm), and of 500 starts d1 / d2 / d3 / d4 go 95.8 / 96.4 / 81.8 /
# 60.2% → 94.6 / 98.6 / 84.4 / 86.8% (the mean 83.6 → 91.1%); with the support fraction 0.6 / 0.9 (default
# 0.8) d1 93.6 / 94.0%, d4 62 / 87.6%. One leaf at a time (d1 / d4): 17 95.8 / 85.2%, 16 93.6 / 61.8%, 2, 3,
# 4, 7 or 19 95.8 / 60.2%. Leaf 16 is the one with a child (19 is purged into it): its failures stall on 19's
# faces, where the two purges compound. Capping the growth at 3 / 6 / 10 times the previous support: d1 94.0 /
# 93.6 / 93.8%, d4 61.8 / 61.4 / 86.8%. Kept (htjax.world._kept_boundaries), for the leaves into which no
# child was purged (4, 7, 17 and 19 of cluttered's leaves): d1 / d2 / d3 / d4 95.8 / 96.4 / 81.6 / 85.2% (500
# starts; d3 one start lower than the 81.8% before, d4 25 points higher); at the 100 starts below d4 60 → 82%,
# d3 77% (unchanged); office's six goals, hardware's four and the 20 random forests (94.75%) unchanged:
# office's and hardware's supports do not change, and in 19 of the forests one to three leaves' supports grow
# (forest 12's leaf 6: 77 → 174 mm) but every forest's rate stays the same. The incremental update
# (htjax.world._supports_after_add) recomputes a leaf whose parent gains a child, and one whose kept samples
# the new obstacle hides, so that it still equals a rebuild.
# cluttered d3 with these supports (500 starts, 81.6%): of its 92 failures 31 arrive with 3,000 more steps
# (slow: 3,000 steps had left 16 of the 92 by the workspace's right side, x > 4.75 m), 40 with 12,000 more;
# the 52 left are stuck (2-cycles) at the faces of the depth-4 chain 0 → 1 → 2 → 3 → 4 (leaf 4: 17, leaf 3: 9,
# leaf 2: 3), of leaf 16 (15, into which 19 is purged), at the workspace boundary (6) and by root 10 and its
# leaf 9 (2). On top of them (500 starts, d1 / d2 / d3 / d4): leaves 2 and 3 also enlarged (they have
# children; 43 → 88 and 101 → 154 mm) change no goal's rate; leaf 16 also enlarged gives 94.6 / 98.6 / 84.4 /
# 86.8% (the mean 89.75 → 91.1%, but d1 below the target it meets). K with these supports (cluttered, 500
# starts, d1 / d2 / d3 / d4; the default K = N + 1 = 8 gives 95.8 / 96.4 / 81.6 / 85.2%, mean 89.75%): K =
# 8.25 97.8 / 96.4 / 85.0 / 85.2% (91.1%), 8.5 97.2 / 96.4 / 90.4 / 86.4% (92.6%), 8.75 96.6 / 96.2 / 91.8 /
# 82.2% (91.7%), 9 96.4 / 95.8 / 92.4 / 81.4% (91.5%), 9.5 96.2 / 96.0 / 92.2 / 80.0% (91.1%). Not made the
# default: K = N + 1.5 takes the 20 random forests 94.75 → 93.25%, and N + 1.25 leaves them at 94.75% but
# takes office's d3 56 → 51% and hardware's d2 100 → 98.5% (200 starts; office's other goals within two
# starts), and a scenario's fixed K would also bind its missions' worlds, whose N grows as obstacles are found
# (at K = 8.5, two trees more than cluttered's 7, such as spurious fitted obstacles, make K ≤ N, which
# World.build refuses).
OTHER_REGION_FLOOR = {
    ("office", "p2"): 0.05, ("office", "d1"): 0.05, ("office", "d2"): 0.01, ("office", "d3"): 0.48,
    ("office", "u1"): 0.11, ("cluttered", "d2"): 0.90, ("cluttered", "d3"): 0.70, ("cluttered", "d4"): 0.76,
}
OTHER_REGIONS = [("office", r) for r in ("p2", "d1", "d2", "d3", "u1")] + [
    ("cluttered", r) for r in ("d2", "d3", "d4")] + [("hardware", r) for r in ("d1", "d2", "d3")]


@pytest.mark.slow
@pytest.mark.parametrize("name,region", OTHER_REGIONS)
def test_plain_descent_to_the_other_regions(scenarios, name, region):
    """Plain descents to the scenario's other regions (the issue's 95% holds for every goal, not only the
    first): ≥ 95% of 100 starts, or the recorded gap (conftest.known_gap)."""
    sc = scenarios[name]
    g = np.asarray(sc.regions[region].center)
    starts = free_samples(sc.world, 100, seed=5)
    out = descend(sc.world, jnp.asarray(g), jnp.asarray(starts), n_steps=3000, h=0.02, mode="plain")
    rate = float(np.mean(np.linalg.norm(np.asarray(out) - g, axis=1) < 0.02))
    if (name, region) in OTHER_REGION_FLOOR:
        floor = OTHER_REGION_FLOOR[name, region]
        known_gap(rate, floor, 0.95, f"{name} {region}: plain descents reaching it")
    assert rate >= 0.95, f"{rate:.1%} reached"


@functools.lru_cache(maxsize=2)
def _forests(n_starts: int = 100):
    """The 20 seeded random forests of overlapping obstacles (depth ≥ 2, no walls): (world, goal, n_starts
    starts). The plain-descent tests take issue #2's 500 starts per forest; the notes' rates are over 100
    (another draw: free_samples(w, 100, seed) is not the first 100 of free_samples(w, 500, seed))."""
    out = []
    for seed in range(20):
        ws, obs = random_forest(100 + seed, 8, 2, (4.0, 4.0), gap=0.3)
        w = World.build(ws, obs)
        out.append((w, free_samples(w, 1, seed=seed)[0], free_samples(w, n_starts, seed=seed + 1)))
    return tuple(out)


def _forest_rates(n_steps: int, h: float, mode: str, n_starts: int = 100) -> np.ndarray:
    """Per forest, the fraction of its n_starts starts whose descent ends within 0.02 m of its goal."""
    rates = []
    for w, g, starts in _forests(n_starts):
        out = np.asarray(descend(w, jnp.asarray(g), jnp.asarray(starts), n_steps=n_steps, h=h, mode=mode))
        rates.append(np.mean(np.linalg.norm(out - g, axis=1) < 0.02))
    return np.asarray(rates)


@pytest.mark.slow
def test_model_space_descent_in_random_forests():
    """The topology check of the built-in scenarios in the 20 random forests: from every one of 2,000
    starts (100 per forest) the point-world descent reaches the goal (measured 2026-12-18: 100% in every
    forest)."""
    rates = _forest_rates(n_steps=1000, h=0.05, mode="point")
    assert np.all(rates == 1.0), np.round(rates, 3).tolist()


# benchmarks/harmonic_oracle.py's Oracle in the 20 forests below (the test's goals and 100 starts each, 800
# steps of 2 cm, 1 cm grid; 2026-12-24): 100% in every forest, against the engine's 94.75%.
@pytest.mark.slow
def test_plain_descent_in_random_forests():
    """20 seeded random forests of overlapping obstacles (depth ≥ 2, no walls), 500 starts each (issue #2
    asks ≥ 99%). Measured 2026-12-24 with these 10,000 starts: 94.05% (68–100% per forest), 98.03% with
    3,200 steps of 5 mm. The rest of these notes counted 100 starts per forest. Measured 2026-12-21: 94.8%
    on average (77–100% per forest) with purge supports of uniform width; 2026-12-18, with the supports
    {β_i < δ_i}: 91.5% (91.3% before the workspace switch's
    squared star product; 50–100% per forest; 94.5% with the paper's purge switch, 94.4% with the compact
    support but σ = A). What follows was measured with the supports {β_i < δ_i}; forests 11, 14, 16 and
    18 (77–87%) kept their rates within 3 points under the new supports, forests 4, 6 and 19 rose to
    96–100%. The failures are not minima: in forest 14 they
    alternate between two points 2 cm apart across a valley under 1 mm wide (det J ≈ 400–740 there, the
    valley floor keeps descending), which a fixed 2 cm normalised step cannot follow; a step that halves
    until φ decreases ends in the same valleys (88% after 800 steps, 92% after 3,000). Over all 20 forests the
    failures are stuck, not slow: 91.9% after 3,000 fixed steps; a step halved whenever the direction reverses
    (and grown by 1.2 while it does not) reaches 90.0% after 800. In forest 19 (53%) they 2-cycle across the
    outer fringe of leaf 1's purge support (β₁ = 0.78 and 1.13, δ₁ = 1), where σ₁ rises while T₁ − q is
    large: supports capped lower (E = 0.25 / 0.1 / 0.05) give 94.1% / 94.6% / 94.8% here, but cluttered's
    plain descents fall from 91.6% to 49.4% (E ≤ 0.25). Measured 2026-12-23 (the default 94.75%):
    ξ = 0.3 / 0.03 everywhere 95.8% / 94.5%, λ = 3 / 30 94.75% / 94.95%; forests 11 and 14 stay at 78%
    after 3,000 steps, their failures stuck at the faces of the depth-1 and depth-2 leaves on the far side
    of the tree from the goal (the purge squeezes a leaf's perimeter into its parent's arc inside it). Later
    that day: purge supports at 0.6 / 0.95 of the touching growth (default 0.8) 94.45 / 95.1%, forests 11 and
    14 unchanged (78 / 77%); roots at each tree's graph centre instead of its largest obstacle 94.2%
    (forest 16 87 → 100%, forest 6 96 → 80%; 7 of the 20 forests then have depth 1). Measured 2026-12-24
    with smaller steps over the same 16 m of path: h = 5 mm (3,200 steps) 98.0%, h = 2 mm (8,000) 98.5%;
    every forest but 11 then reaches 96–100% (14: 77 → 96 / 98%), and forest 11 stays at 79 / 78%: its
    failures end 1.3-3.4 cm under the long face of leaf 2 (0.76 m x 0.2 m, purged into the end of leaf 1,
    itself a leaf of root 0), where the purges' Jacobian has singular values 5-33 and 0.006-0.05 and the
    plain descent's direction is orthogonal to the model-space flow's (cos 0.00-0.02). Rooting that tree at
    leaf 1 (so 2 is a leaf of depth 1) leaves forest 11 at 78%. Later that day, forests 11 / 14 (2 cm, 800
    steps; default 78 / 77%), not kept: supports with one extent per side in the leaf's frame (each grown
    until it touches a kept boundary, then × 0.8; leaf 2 of forest 11 gets 0.1 / 1.0 / 0.1 / 0.2 m for −x / +x
    / −y / +y against a uniform 0.075 m) 79 / 75%, the failures then gather at leaf 2's far tip (purge
    singular values 4.7 and 0.05); the purge step blended geometrically along its ray, ‖f_i − p_i‖ = r^(1−σ)
    T_r^σ (exact and fold-free as the arithmetic blend is; no fold on a 2 cm grid) 78 / 76%, and with a gain ε
    on β_i inside T_i (ε = 0.1 / 0.01) 76.5 / 76%; both (ε = 0.1) 78 / 73%, at 5 mm 79 / 87% (default 79 /
    96%). A purge along rays from p_i must squeeze the leaf's perimeter into the parent's arc (about 1.7 m
    into 0.2 m for leaf 2, whatever p_i); these radial profiles only move where the squeeze sits. Tried
    2026-12-24, not kept: a purge order other than deepest first (any order that purges children before
    their parents is valid), chosen greedily for the largest supports (the leaf with the largest support
    first: 94.6%; with one step of lookahead, the sum of the log supports: 94.65%); forest 16's leaves 1 and 2
    (supports 13 and 12 mm, limited by their neighbour 7) get 0.31 and 0.17 m that way, and forest 16 stays
    at 87%: the supports' size is not what limits the forests."""
    rates = _forest_rates(n_steps=800, h=0.02, mode="plain", n_starts=500)
    print("plain-descent success per forest:", np.round(rates, 3).tolist())
    known_gap(float(rates.mean()), 0.92, 0.99, "random forests: plain descents reaching the goal")


# A tree's root is the star its leaves are purged into (default: its largest obstacle; World.build(roots=...)
# names others). Measured 2026-12-24 (the 20 forests, the test's goals and starts, 800 steps of 2 cm): every
# member of a tree in turn as its root moves a forest's rate by up to 21 points, by goal: forest 11 (tree
# 0-1-2-6) 78 / 76 / 77 / 99% rooted at 0 (default) / 1 / 2 / 6, forest 16's tree 3-5-6 87 / 100 / 93%,
# forest 18's tree 0-1-2-6 98 / 86 (default) / 80 / 97%; no root lifts forest 14 (71-77%). No geometric rule
# predicted the good roots: not the root nearest the goal, nor the one of least cumulative squeeze (each
# leaf's perimeter outside its parent over the parent's arc inside it, multiplied up the tree: forest 11
# ranks root 6 last), nor the purge's condition numbers (p99 and the share > 10 over 4,000 free points rank
# forests 11 and 16 right, 18 wrong). Probe descents to the goal itself do (htjax.rooting.probe_roots,
# benchmarks/probe_roots.py; h = 2 cm / 5 mm over 16 m): roots probed with 6 random goals (40 starts each,
# 800 steps) 94.75 → 95.55% / 98.0 → 97.3% (forest 11 78 → 99%, 16 87 → 100%, but 5 100 → 86%, 14 at 5 mm 96
# → 78%: a root that suits some goals costs others); probed with the goal itself (from 40 other starts) 94.75
# → 98.05% / 98.0 → 99.45%, no forest lower at 5 mm (the test below). In the built-in scenarios (500 starts,
# 3,000 steps of 2 cm): the default roots are already the probe's choice for every office goal; in cluttered
# a probe of 40 starts and 800 steps misjudges (d4 85.2 → 71.4%: its descents need more steps), one of 100
# starts and 3,000 steps gives d1 / d2 / d3 / d4 95.8 (the defaults) / 99.2 / 81.4 / 94.6% against 95.8 /
# 96.4 / 81.6 / 85.2% (d4: the depth-4 chain 0 → 1 → 2 → 3 → 4 rooted at 2; d2: roots 17 and 19 for 5 and
# 18). That chain rooted at 2 for every goal (World.build(roots=[2]), the rest default): 95.4 / 95.6 / 85.8 /
# 94.6% (mean 89.75 → 92.85%), not kept for the scenario: its forest is then 2 deep, where cluttered is built
# to exercise depth 4. With steps of 5 mm (12,000, 60 m of path; same 500 starts) cluttered's d1 / d2 / d3 /
# d4 reach 92.4 / 95.8 / 90.2 / 88.2% with the default roots (d1 lower than at 2 cm, not examined) and 92.6 /
# 95.6 / 94.6 / 95.0% with the chain rooted at 2.
@pytest.mark.slow
def test_plain_descent_in_random_forests_with_roots_probed_for_the_goal():
    """Issue #2's ≥ 99% in the 20 random forests (500 starts each), with two choices the issue leaves open:
    each tree rooted where probe descents to the goal reach it most often (htjax.rooting.probe_roots with
    goals=[goal], 40 starts of its own, 800 steps of 2 cm) and steps of 5 mm (3,200, the same 16 m of path).
    Measured 2026-12-24: 99.53% (96.8–100% per forest; 98.03% with the default roots); with 100 starts per
    forest 99.45% (98.0%; at 2 cm 94.75% → 98.05%)."""
    from htjax.rooting import probe_roots

    rates = []
    for s, (w, g, starts) in enumerate(_forests(500)):
        ws, obs = random_forest(100 + s, 8, 2, (4.0, 4.0), gap=0.3)
        probe = probe_roots(ws, obs, goals=g[None], seed=1000 + s)
        wp = w if probe.roots == probe.default else World.build(ws, obs, roots=probe.roots)
        out = np.asarray(descend(wp, jnp.asarray(g), jnp.asarray(starts), n_steps=3200, h=0.005))
        rates.append(np.mean(np.linalg.norm(out - g, axis=1) < 0.02))
    print("plain-descent success per forest, probed roots, 5 mm:", np.round(rates, 3).tolist())
    assert np.mean(rates) >= 0.99, np.round(rates, 3).tolist()


def test_tiled_plain_descent_takes_the_same_steps():
    """descend(..., tiled=True) (the whole batch through the tiled grid kernel, Morton re-sorted every 100
    steps) ends where the point-by-point descents do, start by start, in one of the random forests (ends
    within 1e-9 m over 250 steps, across two re-sorts), and refuses the other modes."""
    ws, obs = random_forest(100, 8, 2, (4.0, 4.0), gap=0.3)
    w = World.build(ws, obs)
    g = jnp.asarray(free_samples(w, 1, seed=0)[0])
    starts = jnp.asarray(free_samples(w, 300, seed=1))
    a = np.asarray(descend(w, g, starts, n_steps=250, h=0.02))
    b = np.asarray(descend(w, g, starts, n_steps=250, h=0.02, tiled=True))
    assert np.max(np.linalg.norm(a - b, axis=1)) < 1e-9
    assert np.max(np.linalg.norm(b - np.asarray(starts), axis=1)) > 0.5  # they moved
    with pytest.raises(ValueError, match="tiled=True needs mode='plain'"):
        descend(w, g, starts, n_steps=2, mode="model", tiled=True)
    with pytest.raises(ValueError, match="mode must be 'plain', 'model' or 'point', got mode='newton'"):
        descend(w, g, starts, n_steps=2, mode="newton")


def test_descent_atlas_takes_the_step_and_the_region():
    """benchmarks/descent_atlas.py descends towards the region it is given, in steps of the h it is given (no
    descent travels further than steps·h), and names the scenario's regions when given another."""
    import pathlib

    atlas = benchmark_module("descent_atlas").atlas
    path = str(pathlib.Path(__file__).parents[1] / "benchmarks" / "scenarios" / "one_wall.yaml")
    row = atlas(path, {}, n=4, steps=32, mode="plain", seed=5, region="high", h=0.005)
    assert row["region"] == "high" and row["goal"] == [1.0, 2.5] and row["h"] == 0.005
    assert 0.0 < row["max_travel"] <= 32 * 0.005 + 1e-9
    with pytest.raises(SystemExit, match=r"one_wall has regions \['high', 'low'\]"):
        atlas(path, {}, n=2, steps=16, mode="plain", seed=5, region="nope")


def test_descent_atlas_runs_one_variant_per_override(tmp_path, capsys):
    """descent_atlas's command line builds one world per value of each override (--lam, --xi, --delta, ...;
    the product of them), records them in its JSON rows and prints them in its table."""
    import json
    import pathlib

    main = benchmark_module("descent_atlas").main
    path = str(pathlib.Path(__file__).parents[1] / "benchmarks" / "scenarios" / "one_wall.yaml")
    out, js = tmp_path / "atlas.png", tmp_path / "atlas.json"
    main([path, "--lam", "3", "30", "--xi", "0.05", "--n", "4", "--steps", "32", "--out", str(out),
          "--json", str(js)])
    rows = json.loads(js.read_text())
    assert [r["params"] for r in rows] == [{"lam": 3.0, "xi": 0.05}, {"lam": 30.0, "xi": 0.05}]
    assert out.exists() and "lam=30, xi=0.05" in capsys.readouterr().out


@functools.lru_cache(maxsize=1)
def _prespread():
    """benchmarks/prespread_prototype.py's (module, world, Ξ, Ξ⁻¹, Φ_{F→S}) in one_wall (64 harmonics,
    g₁ = 0.1)."""
    import pathlib

    from htjax.scenario import load_scenario

    pp = benchmark_module("prespread_prototype")
    w = load_scenario(pathlib.Path(__file__).parents[1] / "benchmarks" / "scenarios" / "one_wall.yaml").world
    a, b, k, (dmin, dmax) = pp.spread_harmonics(w, 64)
    assert 0 < dmin < 1 < 5 < dmax  # the base arc is spread, the rest of the boundary squeezed, nothing folds
    return (pp, w) + tuple(pp.spread_purge(w, a, b, k, 0.1))


def test_prespread_prototype_purges_the_wall_exactly_without_folds():
    """The prototype of issue #2's boundary spreading (not the engine) keeps what its measured rates rest on,
    in one_wall: Ξ⁻¹ inverts Ξ, the wall's boundary goes onto the workspace's, and the map's Jacobian is
    positive and finite on free points, at and next to the wall's faces."""
    import jax

    from htjax.transforms._betas import workspace_gauge

    pp, w, xi, xi_inv, f2s = _prespread()
    q = jnp.asarray(free_samples(w, 200, seed=3))
    assert float(jnp.max(jnp.abs(jax.vmap(lambda p: xi_inv(xi(p)))(q) - q))) < 1e-12
    wall = pp._boundary(w, w.centers[0], w.half[0], w.rot[0], w.kappa[0], 400)
    wall = wall[np.asarray(jax.vmap(lambda p: workspace_gauge(w, p))(jnp.asarray(wall))) < 1]
    assert len(wall) > 100
    g0 = jax.vmap(lambda p: workspace_gauge(w, f2s(w, p)))(jnp.asarray(wall))
    np.testing.assert_allclose(np.asarray(g0), 1.0, atol=1e-9)
    faces = [[2.2 + d, y] for d in (1e-6, 1e-3, 0.05) for y in (0.3, 1.0, 1.7)]
    pts = jnp.concatenate([q, jnp.asarray(faces)])
    J = jax.vmap(jax.jacfwd(lambda p: f2s(w, p)))(pts)
    det = np.asarray(J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0])
    assert np.all(np.isfinite(det)) and np.all(det > 0), det.min()


@pytest.mark.xfail(
    strict=True,
    reason="the prototype's spread slides the bottom side's points next to the wall (x 1.34-1.78 m) round "
    "the corner, where rays from p_i do not enter: they map up to 1.6 cm inside",
)
def test_prespread_prototype_keeps_the_workspace_boundary():
    """The workspace's own boundary (outside the wall) stays on it under the prototype's Φ_{F→S}."""
    import jax

    from htjax.transforms._betas import workspace_gauge

    pp, w, xi, xi_inv, f2s = _prespread()
    ws = pp._boundary(w, w.ws_center, w.ws_half, w.ws_rot, w.ws_kappa, 400)
    ws = ws[w.is_free_np(0.999 * ws + 0.001 * np.asarray(w.ws_center))]
    g0 = jax.vmap(lambda p: workspace_gauge(w, f2s(w, p)))(jnp.asarray(ws))
    np.testing.assert_allclose(np.asarray(g0), 1.0, atol=1e-9)


@pytest.mark.slow
def test_recentring_conditions_plain_descents_between_walls():
    """World.build(recentre=True) (htjax.fields.model_alpha) in benchmarks/scenarios/two_walls.yaml, 64
    starts, 3,000 steps of 2 cm: plain descents reach both goals from ≥ 95% (measured 100 / 100%) where the
    paper's chain reaches 23 / 34%, and the point-world descent still reaches the goal from every start."""
    from conftest import two_walls

    for recentre, lo, hi in ((True, 0.95, 1.0), (False, 0.0, 0.5)):
        sc, w = two_walls(recentre)
        starts = jnp.asarray(free_samples(w, 64, seed=5))
        for region in ("low", "far"):
            g = np.asarray(sc.regions[region].center)
            out = np.asarray(descend(w, jnp.asarray(g), starts, n_steps=3000, h=0.02, mode="plain"))
            rate = np.mean(np.linalg.norm(out - g, axis=1) < 0.02)
            assert lo <= rate <= hi, (recentre, region, rate)
    sc, w = two_walls(True)
    out = np.asarray(descend(w, jnp.asarray(g), starts, n_steps=1000, h=0.05, mode="point"))
    assert np.all(np.linalg.norm(out - g, axis=1) < 0.02)


@functools.lru_cache(maxsize=1)
def _oracle_office():
    """benchmarks/harmonic_oracle.py's module and its oracle for office's p1 on a 1 cm grid."""
    from htjax.scenario import load_scenario

    ho = benchmark_module("harmonic_oracle")
    sc = load_scenario("office")
    return ho, sc, ho.Oracle(sc.world, np.asarray(sc.regions["p1"].center), res=0.01)


def test_harmonic_oracle_is_harmonic_to_relative_precision_behind_doors():
    """The oracle's v (benchmarks/harmonic_oracle.py) satisfies the 5-point Laplace equation relative to v
    itself, 1e-10, at every free cell of office, including the far rooms where v < 1e-13 (there a solve for
    u = 1 − v would have rounded u to 1); every free cell is reached (office's free space is connected at
    1 cm), and v < 1 off the goal's disk (no interior maximum)."""
    ho, sc, o = _oracle_office()
    lv, free = o.log_v, o.free
    assert np.array_equal(np.isfinite(lv), free)
    goal = lv == 0.0
    inner = free & ~goal
    inner[[0, -1], :] = inner[:, [0, -1]] = False
    i, j = np.nonzero(inner)
    stencil = sum(np.exp(lv[i + di, j + dj] - lv[i, j]) for di, dj in ho.NEIGHBOURS)  # Σ v_nb / v
    assert np.max(np.abs(stencil - 4.0)) < 1e-10
    assert np.sum(lv[inner] < np.log(1e-13)) > 1000  # far rooms: only a relative check says anything there
    assert np.all(lv[inner] < 0.0)


def test_harmonic_oracle_descends_to_the_goal_round_the_walls():
    """Plain descents on the oracle's interpolant follow it round office's walls: from 24 starts across the
    office (3,000 steps of 2 cm) every one ends within 2 cm of p1, which the engine's φ_T reaches from the
    starts in p1's own room only (the notes above)."""
    ho, sc, o = _oracle_office()
    starts = free_samples(sc.world, 24, seed=5)
    d = o.ascent_direction(starts)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    ends = o.descend(starts, n_steps=3000, h=0.02)
    assert np.all(np.linalg.norm(ends - o.goal, axis=1) < 0.02)
    assert np.sum(starts[:, 0] > 1.3) >= 12  # most start outside p1's room (x < 0.8, y < 1.3)


def test_chain_conditioning_stages_compose_to_the_chain():
    """benchmarks/chain_conditioning.py in one_wall (no stars), 20 free points: the product of its four stage
    Jacobians is htjax.fields.model_map's Jacobian, its plain direction is −∇φ_T's (htjax.gradient), and
    sphere→point, the identity without stars, has condition number 1 and tilts nothing."""
    import pathlib

    import jax

    import htjax
    from htjax.fields import model_map
    from htjax.scenario import load_scenario

    cc = benchmark_module("chain_conditioning")
    sc = load_scenario(pathlib.Path(__file__).parents[1] / "benchmarks" / "scenarios" / "one_wall.yaml")
    w, g = sc.world, np.asarray(sc.regions["low"].center)
    pts = free_samples(w, 20, seed=7)
    f = jax.jit(lambda q: cc.point_report(w, jnp.asarray(g), q))
    jac = jax.jit(jax.jacfwd(lambda p: model_map(w, p, jnp.asarray(g))))
    grads = np.asarray(htjax.gradient(w, g, pts))
    for q, grad in zip(pts, grads, strict=True):
        conds, tilts, _, plain, _, J_chain, product = (np.asarray(a) for a in f(jnp.asarray(q)))
        J_ref = np.asarray(jac(jnp.asarray(q)))
        np.testing.assert_allclose(product, J_ref, rtol=1e-9, atol=1e-9 * np.abs(J_ref).max())
        np.testing.assert_allclose(J_chain, J_ref, rtol=1e-12, atol=1e-12 * np.abs(J_ref).max())
        cos = plain @ -grad / (np.linalg.norm(plain) * np.linalg.norm(grad))
        assert cos > 1 - 1e-9, (q, cos)
        assert conds[2] == 1.0 and tilts[2] < 1e-5, (conds, tilts)  # arccos near 1: ~1e-6°
    row = cc.report(w, g, pts[:8])
    assert set(row["stages"]) == set(cc.STAGES) and row["points"] == 8


def test_free_starts_are_free_reproducible_and_checked(scenarios):
    """htjax.descent.free_starts: n free points, the same for the same seed, other ones for another; a bad n
    and a world without free space give errors that say so (no endless loop)."""
    from htjax.descent import free_starts

    w = scenarios["hardware"].world
    a, b, c = free_starts(w, 50, seed=3), free_starts(w, 50, seed=3), free_starts(w, 50, seed=4)
    assert a.shape == (50, 2) and np.all(w.is_free_np(a))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    with pytest.raises(ValueError, match="n must be a positive integer, got n=0"):
        free_starts(w, 0)

    class Blocked:  # a world whose every point is taken
        workspace = w.workspace

        @staticmethod
        def is_free_np(q):
            return np.zeros(len(q), bool)

    with pytest.raises(ValueError, match="is there free space"):
        free_starts(Blocked(), 3)


@functools.lru_cache(maxsize=1)
def _conformal_one_wall():
    """benchmarks/conformal_walls_prototype.py's module, one_wall's scenario, Room and fitted ConformalMap."""
    import pathlib

    from htjax.scenario import load_scenario

    cw = benchmark_module("conformal_walls_prototype")
    sc = load_scenario(pathlib.Path(__file__).parents[1] / "benchmarks" / "scenarios" / "one_wall.yaml")
    room = cw.Room(sc.world)
    return cw, sc, room, cw.ConformalMap(room, room.centre(), n_poles=16, degree=60, d_min=5e-4, inner=0.7)


def test_conformal_walls_prototype_maps_the_room_onto_the_disk():
    """The prototype of a conformal wall map (benchmarks/conformal_walls_prototype.py, not the engine) in
    one_wall: z₀ lies in the room (the workspace's centre lies in the wall), the fitted f takes the room's
    boundary onto the unit circle (|ln|f|| < 1e-3 on samples three times finer than the fit's; measured
    1.5e-4), every free point strictly inside it, and it is conformal: jax's Jacobian of f is a positive
    multiple of a rotation."""
    import jax

    cw, sc, room, cm = _conformal_one_wall()
    assert room.margin(room.centre()[None])[0] > 0 and room.margin(np.asarray(room.ws.center)[None])[0] < 0
    assert cm.check_error < 1e-3, cm.check_error
    q = free_samples(sc.world, 300, seed=3)
    assert np.all(np.abs(cm.f_np(q[:, 0] + 1j * q[:, 1])) < 1.0)
    p = cm.jax_params()
    J = np.asarray(jax.vmap(jax.jacfwd(lambda x: (lambda w: jnp.stack([w.real, w.imag]))(cw.f_jax(p, x))))(
        jnp.asarray(q[:20])))
    np.testing.assert_allclose(J[:, 0, 0], J[:, 1, 1], rtol=1e-8, atol=1e-12)  # Cauchy–Riemann
    np.testing.assert_allclose(J[:, 0, 1], -J[:, 1, 0], rtol=1e-8, atol=1e-12)
    assert np.all(J[:, 0, 0] ** 2 + J[:, 1, 0] ** 2 > 0)


def test_conformal_prototype_reweighted_fit_moves_the_boundary_less():
    """ConformalMap(reweight=2): the least squares refitted twice with each boundary sample weighted by
    1/|∇ln|f|| there, so that it minimises how far the fitted boundary lies from the true one
    (|ln|f||/|∇ln|f||, in metres) rather than |ln|f||. The slope it weighs by (slope_np, the Arnoldi basis
    differentiated by its recurrence) agrees with jax's gradient of ln|f|; in one_wall the displacement falls
    from over 1 cm (measured 5.3 cm, where the room's corners make |f'| small) to under 1 mm (0.11 mm), and
    the free points stay inside the disk."""
    import jax

    cw, sc, room, cm = _conformal_one_wall()
    p = cm.jax_params()
    q = free_samples(sc.world, 40, seed=4)
    lnabs = lambda x: jnp.log(jnp.abs(cw.f_jax(p, x)))  # noqa: E731
    slope = np.linalg.norm(np.asarray(jax.vmap(jax.grad(lnabs))(jnp.asarray(q))), axis=1)
    np.testing.assert_allclose(cm.slope_np(q[:, 0] + 1j * q[:, 1]), slope, rtol=1e-8)
    rw = cw.ConformalMap(room, room.centre(), n_poles=16, degree=60, d_min=5e-4, inner=0.7, reweight=2)
    assert cm.displacement > 0.01 and rw.displacement < 1e-3, (cm.displacement, rw.displacement)
    q = free_samples(sc.world, 300, seed=3)
    assert np.all(np.abs(rw.f_np(q[:, 0] + 1j * q[:, 1])) < 1.0)


@pytest.mark.slow
def test_conformal_walls_prototype_descends_where_the_purged_wall_stalls():
    """The prototype's walls-alone potential ln|M_a(f(q))|² (the room's Green function of the goal) takes the
    tests' plain descents (3,000 steps of 2 cm) to one_wall's "low" from ≥ 95% of 64 starts (measured 100%),
    where the engine's purged wall reaches 47.5% of 200 (the scenario's notes): none from beyond the wall."""
    from htjax.fields import free_margin

    cw, sc, room, cm = _conformal_one_wall()
    p = cm.jax_params()
    g = jnp.asarray(sc.regions["low"].center)
    a = cw.f_jax(p, g)
    ends = cw.plain_descents(lambda q: cw.green_walls(p, q, a), lambda q: free_margin(sc.world, q) > 0, g,
                             free_samples(sc.world, 64, seed=5))
    rate = np.mean(np.linalg.norm(ends - np.asarray(g), axis=1) < 0.02)
    assert rate >= 0.95, rate


def test_conformal_prototype_purged_variant_runs_the_engine_point_world(tmp_path, capsys):
    """The prototype's ``--purged`` comparison (its disk potentials on the engine's own point world, walls
    purged radially, no fit): a row per kind, ε and region in its JSON and table. Its potential is −∞ at
    the goal, and off one_wall's east face (x = 2.2, y = 1) finite from 30 cm to 1 mm with the purge's valley
    in it (measured 0.064 / −0.019 / 0.389 / 1.186 at 30 / 10 / 1 / 0.1 cm for "low", ε = 0.3): it falls
    towards the face, then rises. Nearer than ~0.1 mm it is NaN (purged_potential's docstring)."""
    import json
    import pathlib

    cw = benchmark_module("conformal_walls_prototype")
    path = str(pathlib.Path(__file__).parents[1] / "benchmarks" / "scenarios" / "one_wall.yaml")
    out = tmp_path / "purged.json"
    cw.main([path, "--purged", "--kind", "relative", "--eps", "0.3", "--region", "high", "--n", "3",
             "--steps", "4", "--out", str(out)])
    rows = json.loads(out.read_text())
    assert [(r["potential"], r["eps"], r["region"]) for r in rows] == [("purged-relative", 0.3, "high")]
    assert all(0.0 <= r["rate"] <= 1.0 for r in rows) and "relative" in capsys.readouterr().out
    import jax

    from htjax.scenario import load_scenario

    sc = load_scenario(path)
    w, g = sc.world, jnp.asarray(sc.regions["low"].center)  # the world built outside the trace below
    room = cw.Room(w)
    f = jax.jit(lambda x: cw.purged_potential(w, room, x, g, "relative", None, 0.3))
    pot = lambda x: float(f(jnp.asarray(x, dtype=jnp.float64)))  # noqa: E731
    assert pot(g) == -np.inf
    face = [pot([2.2 + d, 1.0]) for d in (0.3, 0.1, 0.01, 1e-3)]  # towards the wall's east face (x = 2.2)
    assert np.all(np.isfinite(face)) and face[1] < min(face[0], face[2]) and face[3] > face[2], face


def test_conformal_prototype_relative_potential_descends_from_a_crowded_cluster():
    """The prototype's disk potentials (benchmarks/conformal_walls_prototype.disk_potential) where the Riemann
    map crowds a far room against the circle: six stars' points and 300 starts within ~1e-5 of it, the goal
    at 0, normalised steps of 0.05 (1 − |u|²). ``relative`` (no minimum but the goal, for any ε > 0) reaches
    the goal from every start at ε = 1; ``green`` at ε = 0.2, whose subharmonic ε term outweighs its harmonic
    part there, from 83% (measured), and ``relative`` at ε = 0.03 from 96% (its failures slide in a valley
    1e-6 off the circle, not at a critical point: its barrier is weak)."""
    import jax

    cw = benchmark_module("conformal_walls_prototype")
    rng = np.random.default_rng(0)
    t0 = rng.uniform(0, 2 * np.pi)
    pts = []
    for _ in range(6):
        r, dt = 1 - 1e-5 * rng.uniform(0.3, 3), 1e-5 * rng.uniform(-3, 3, 2)
        pts.append(complex(r * np.cos(t0 + dt[0]), r * np.sin(t0 + dt[1])))
    rr, tt = 1 - 1e-5 * rng.uniform(0.1, 5, 300), t0 + 1e-5 * rng.uniform(-5, 5, 300)
    starts = jnp.asarray(np.stack([rr * np.cos(tt), rr * np.sin(tt)], 1))

    def rate(kind, eps):
        grad = jax.grad(lambda x: cw.disk_potential(x[0] + 1j * x[1], pts, kind, 7.0, eps))

        def step(_, x):
            g = grad(x)
            s = jnp.minimum(0.05 * (1 - jnp.sum(x**2)), jnp.linalg.norm(x))
            moved = x - s * g / jnp.maximum(jnp.linalg.norm(g), 1e-300)
            return jnp.where(jnp.linalg.norm(x) < 1e-3, x, moved)

        ends = jax.jit(jax.vmap(lambda x: jax.lax.fori_loop(0, 6000, step, x)))(starts)
        return float(np.mean(np.linalg.norm(np.asarray(ends), axis=1) < 0.01))

    assert rate("relative", 1.0) == 1.0
    assert rate("green", 0.2) < 0.9
