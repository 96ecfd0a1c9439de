# stlpy benchmark EitherOr (Kurtz & Lin), geometry from vincekurtz/stlpy examples/either_or.py
# (goal (7,8,8,9), target_one (1,2,6,7), target_two (7,8,4.5,5.5), obstacle (3,5,4,6),
# dwell_time 5, x0 (2, 2); the example has T = 20, issue 9 also asks for T = 25) and the spec
# of stlpy/benchmarks/either_or.py:
#   F[0,T-dwell] (G[0,dwell] T1 | G[0,dwell] T2) & G[0,T] !O & F[0,T] G.
# Issue 9 settings: 1 s steps, |u| <= 0.5, |v| <= 1; windows inclusive in discrete time.
# Workspace: stlpy's plot limits 0..10.
name: stlpy_either_or
horizon: 20
start: [2.0, 2.0]
workspace: {min: [0, 0], max: [10, 10]}
limits: {velocity: 1.0, acceleration: 0.5}
regions:
  O: {min: [3, 4], max: [5, 6]}
  T1: {min: [1, 6], max: [2, 7]}
  T2: {min: [7, 4.5], max: [8, 5.5]}
  GOAL: {min: [7, 8], max: [8, 9]}
spec: "F[0,15] (G[0,5] T1 | G[0,5] T2) & G[0,20] !O & F[0,20] GOAL"
