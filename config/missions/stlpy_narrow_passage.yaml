# stlpy benchmark NarrowPassage (Kurtz & Lin), geometry and spec from vincekurtz/stlpy
# stlpy/benchmarks/narrow_passage.py (obstacles (2,5,4,6), (5.5,9,3.8,5.7), (4.6,8,0.5,3.5),
# (2.2,4.4,6.4,11); goals (7,8,8,9), (9.5,10.5,1.5,2.5)):
#   F[0,T] (G1 | G2) & G[0,T] (!O1 & !O2 & !O3 & !O4),
# with T = 25 and x0 (3, 3.6) from examples/narrow_passage.py.
# Issue 9 settings: 1 s steps, |u| <= 0.5, |v| <= 1; windows inclusive in discrete time.
# Workspace: stlpy's plot limits 0..12 (O4 reaches y = 11, G2 x = 10.5; the example's state
# bounds are 0..10, which cut G2 in half).
name: stlpy_narrow_passage
horizon: 25
start: [3.0, 3.6]
workspace: {min: [0, 0], max: [12, 12]}
limits: {velocity: 1.0, acceleration: 0.5}
regions:
  O1: {min: [2, 4], max: [5, 6]}
  O2: {min: [5.5, 3.8], max: [9, 5.7]}
  O3: {min: [4.6, 0.5], max: [8, 3.5]}
  O4: {min: [2.2, 6.4], max: [4.4, 11]}
  G1: {min: [7, 8], max: [8, 9]}
  G2: {min: [9.5, 1.5], max: [10.5, 2.5]}
spec: "F[0,25] (G1 | G2) & G[0,25] (!O1 & !O2 & !O3 & !O4)"
