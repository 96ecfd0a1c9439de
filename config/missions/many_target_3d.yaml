# Thesis section 5.2, three-dimensional Many-Target: the same five target pairs at heights within
# z in [0.5, 1.0] (boxes 0.3 m tall), the obstacle spanning the whole altitude band. The thesis
# dropped the fifth pair from its constraints to find a plan; all five are required here.
name: many_target_3d
horizon: 50
start: [-1.5, -1.5, 0.5]
workspace: {min: [-1.5, -1.5, 0.5], max: [1.5, 1.5, 1.0]}
limits: {velocity: 0.5, acceleration: 0.25}
regions:
  O: {min: [-0.3, -0.3, 0.5], max: [0.3, 0.3, 1.0]}
  A1: {min: [-0.65, -1.35, 0.5], max: [-0.05, -0.75, 0.8]}
  B1: {min: [0.05, 0.75, 0.7], max: [0.65, 1.35, 1]}
  A2: {min: [0.05, -1.35, 0.7], max: [0.65, -0.75, 1]}
  B2: {min: [-0.65, 0.75, 0.5], max: [-0.05, 1.35, 0.8]}
  A3: {min: [0.75, -0.65, 0.6], max: [1.35, -0.05, 0.9]}
  B3: {min: [-1.35, 0.05, 0.5], max: [-0.75, 0.65, 0.8]}
  A4: {min: [0.75, 0.05, 0.5], max: [1.35, 0.65, 0.8]}
  B4: {min: [-1.35, -0.65, 0.65], max: [-0.75, -0.05, 0.95]}
  A5: {min: [0.75, -1.35, 0.65], max: [1.35, -0.75, 0.95]}
  B5: {min: [-1.35, 0.75, 0.55], max: [-0.75, 1.35, 0.85]}
spec: "(F[0,50] A1 | F[0,50] B1) & (F[0,50] A2 | F[0,50] B2) & (F[0,50] A3 | F[0,50] B3) & (F[0,50] A4 | F[0,50] B4) & (F[0,50] A5 | F[0,50] B5) & G[0,50] !O"
planner: {N: 9}
