# Thesis section 5.1, Timed Package Delivery (5.5): D1 and D2 within 20 s, then base B between 20 and 40 s, never enter O.
name: timed_delivery
horizon: 40
start: [0.1, 0.1]
workspace: {min: [0, 0], max: [3, 3]}
limits: {velocity: 0.5, acceleration: 0.25}
regions:
  O: {min: [1.1, 1.1], max: [1.9, 1.9]}
  D1: {min: [2.2, 0.4], max: [2.8, 1]}
  D2: {min: [0.4, 2.2], max: [1, 2.8]}
  B: {min: [0.2, 0.2], max: [0.8, 0.8]}
spec: "F[0,20] D1 & F[0,20] D2 & F[20,40] B & G[0,40] !O"
