# stlpy's DoorPuzzle (N = 2 key-door pairs) as config/missions/stlpy_door_puzzle.yaml, with the
# horizon and every window at 30 s instead of 25. At T = 25, with issue 9's per-axis limits
# |v| <= 1 m/s and |a| <= 0.5 m/s^2, no trajectory satisfies it (`stl-certify
# stlpy_door_puzzle` proves it); at 30 s one does: the planner's free-tangent fallback finds it.
# Not one of stlpy's own settings: stlpy's example runs T = 25 with |v| <= 2.
name: stlpy_door_puzzle_30
horizon: 30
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
spec: "G[0,30] (!O1 & !O2 & !O3 & !O4 & !O5) & (!D1 U[0,30] K1 & !D2 U[0,30] K2) & F[0,30] GOAL"
