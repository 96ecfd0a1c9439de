# stlpy benchmark DoorPuzzle with N = 2 key-door pairs (Kurtz & Lin), geometry and spec from
# vincekurtz/stlpy stlpy/benchmarks/door_puzzle.py (goal (14.1,14.9,4.1,5.9); obstacles
# (8,15.01,-0.01,4), (8,15.01,6,10.01), (3.5,5,-0.01,2.5), (-0.01,2.5,4,6), (3.5,5,7.5,10.01);
# doors (12.8,14,3.99,6.01), (11.5,12.7,3.99,6.01), overlapping the corridor walls slightly;
# keys (1,2,1,2), (1,2,8,9)):
#   G[0,T] (!O1 & ... & !O5) & ((!D1 U[0,T] K1) & (!D2 U[0,T] K2)) & F[0,T] G,
# i.e. "stay out of door i until key i has been visited"; T = 25 and x0 (6, 1) from
# examples/door_puzzle.py (the example allows |v| <= 2; issue 9 uses |v| <= 1).
# The parentheses mirror stlpy's key_constraints = k1d1 & k2d2. stlpy's phi.until(psi, t1, t2)
# is: some step t' in [t1,t2] with psi at t' and phi at steps t1..t'-1.
# Issue 9 settings: 1 s steps, |u| <= 0.5, |v| <= 1; windows inclusive in discrete time.
# Workspace: stlpy's plot limits 0..15 x 0..10, widened by 0.01 m to hold the obstacles.
name: stlpy_door_puzzle
horizon: 25
start: [6.0, 1.0]
workspace: {min: [-0.01, -0.01], max: [15.01, 10.01]}
limits: {velocity: 1.0, acceleration: 0.5}
regions:
  O1: {min: [8, -0.01], max: [15.01, 4]}
  O2: {min: [8, 6], max: [15.01, 10.01]}
  O3: {min: [3.5, -0.01], max: [5, 2.5]}
  O4: {min: [-0.01, 4], max: [2.5, 6]}
  O5: {min: [3.5, 7.5], max: [5, 10.01]}
  D1: {min: [12.8, 3.99], max: [14, 6.01]}
  D2: {min: [11.5, 3.99], max: [12.7, 6.01]}
  K1: {min: [1, 1], max: [2, 2]}
  K2: {min: [1, 8], max: [2, 9]}
  GOAL: {min: [14.1, 4.1], max: [14.9, 5.9]}
spec: "G[0,25] (!O1 & !O2 & !O3 & !O4 & !O5) & (!D1 U[0,25] K1 & !D2 U[0,25] K2) & F[0,25] GOAL"
