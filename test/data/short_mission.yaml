# A 24 s mission for the closed-loop tests: two visits, the second one behind an obstacle.
name: short_mission
horizon: 24
start: [-1.0, -1.0]
workspace: {min: [-1.5, -1.5], max: [1.5, 1.5]}
limits: {velocity: 0.5, acceleration: 0.25}
regions:
  A: {min: [-0.3, -1.3], max: [0.3, -0.7]}
  B: {min: [0.3, 0.2], max: [0.9, 0.8]}
  O: {min: [-0.5, -0.4], max: [0.3, 0.0]}
spec: "F[0,10] A & F[0,24] B & G[0,24] !O"
planner: {N: 7}
