# Thesis section 5.1, Many-Target (5.4), T = 100 s: visit one target of each of five pairs, never enter O.
name: many_target_100
horizon: 100
start: [0.1, 0.1]
workspace: {min: [0, 0], max: [3, 3]}
limits: {velocity: 0.5, acceleration: 0.25}
regions:
  O: {min: [1.2, 1.2], max: [1.8, 1.8]}
  A1: {min: [0.85, 0.15], max: [1.45, 0.75]}
  B1: {min: [1.55, 2.25], max: [2.15, 2.85]}
  A2: {min: [1.55, 0.15], max: [2.15, 0.75]}
  B2: {min: [0.85, 2.25], max: [1.45, 2.85]}
  A3: {min: [2.25, 0.85], max: [2.85, 1.45]}
  B3: {min: [0.15, 1.55], max: [0.75, 2.15]}
  A4: {min: [2.25, 1.55], max: [2.85, 2.15]}
  B4: {min: [0.15, 0.85], max: [0.75, 1.45]}
  A5: {min: [2.25, 0.15], max: [2.85, 0.75]}
  B5: {min: [0.15, 2.25], max: [0.75, 2.85]}
spec: "(F[0,100] A1 | F[0,100] B1) & (F[0,100] A2 | F[0,100] B2) & (F[0,100] A3 | F[0,100] B3) & (F[0,100] A4 | F[0,100] B4) & (F[0,100] A5 | F[0,100] B5) & G[0,100] !O"
