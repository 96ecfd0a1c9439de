# Thesis section 5.1, Two-Target Reach-Avoid (5.3), T = 50 s: stay 5 s in T1 or T2, reach G, never enter O.
name: two_target_50
horizon: 50
start: [0.1, 0.1]
workspace: {min: [0, 0], max: [3, 3]}
limits: {velocity: 0.5, acceleration: 0.25}
regions:
  O: {min: [1, 1], max: [2, 2]}
  T1: {min: [0.3, 2.1], max: [0.9, 2.7]}
  T2: {min: [2.1, 0.3], max: [2.7, 0.9]}
  G: {min: [2.1, 2.1], max: [2.7, 2.7]}
spec: "F[0,45] (G[0,5] T1 | G[0,5] T2) & G[0,50] !O & F[0,50] G"
