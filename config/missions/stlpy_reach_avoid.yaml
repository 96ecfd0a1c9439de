# stlpy benchmark ReachAvoid (Kurtz & Lin), geometry from vincekurtz/stlpy
# examples/reach_avoid.py (goal_bounds (7,8,8,9), obstacle_bounds (3,5,4,6), T = 10, x0 (1, 2))
# and the spec of stlpy/benchmarks/reach_avoid.py: G[0,T] !O & F[0,T] G.
# Issue 9 settings: double integrator with 1 s steps, |u| <= 0.5, |v| <= 1, so T steps = T s
# (stlpy's windows [0,T] are inclusive: samples 0..T). Workspace: stlpy's plot limits 0..10.
name: stlpy_reach_avoid
horizon: 10
start: [1.0, 2.0]
workspace: {min: [0, 0], max: [10, 10]}
limits: {velocity: 1.0, acceleration: 0.5}
regions:
  O: {min: [3, 4], max: [5, 6]}
  GOAL: {min: [7, 8], max: [8, 9]}
spec: "G[0,10] !O & F[0,10] GOAL"
