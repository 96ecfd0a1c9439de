# Thesis section 5.2, two-dimensional Many-Target in the simulator's world frame (the section 5.1
# layout shifted by -1.5 m), flown at the planner's 2D altitude (planner.yaml: altitude_2d, 0.5 m).
name: many_target_2d
horizon: 50
start: [-1.5, -1.5]
workspace: {min: [-1.5, -1.5], max: [1.5, 1.5]}
limits: {velocity: 0.5, acceleration: 0.25}
regions:
  O: {min: [-0.3, -0.3], max: [0.3, 0.3]}
  A1: {min: [-0.65, -1.35], max: [-0.05, -0.75]}
  B1: {min: [0.05, 0.75], max: [0.65, 1.35]}
  A2: {min: [0.05, -1.35], max: [0.65, -0.75]}
  B2: {min: [-0.65, 0.75], max: [-0.05, 1.35]}
  A3: {min: [0.75, -0.65], max: [1.35, -0.05]}
  B3: {min: [-1.35, 0.05], max: [-0.75, 0.65]}
  A4: {min: [0.75, 0.05], max: [1.35, 0.65]}
  B4: {min: [-1.35, -0.65], max: [-0.75, -0.05]}
  A5: {min: [0.75, -1.35], max: [1.35, -0.75]}
  B5: {min: [-1.35, 0.75], max: [-0.75, 1.35]}
spec: "(F[0,50] A1 | F[0,50] B1) & (F[0,50] A2 | F[0,50] B2) & (F[0,50] A3 | F[0,50] B3) & (F[0,50] A4 | F[0,50] B4) & (F[0,50] A5 | F[0,50] B5) & G[0,50] !O"
planner: {N: 9}
