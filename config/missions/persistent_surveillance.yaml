# Thesis section 5.1, Persistent Surveillance (5.6): between 20 and 40 s, see R1 and R2 at least every 20 s.
name: persistent_surveillance
horizon: 60
start: [0.1, 0.1]
workspace: {min: [0, 0], max: [3, 3]}
limits: {velocity: 0.5, acceleration: 0.25}
regions:
  R1: {min: [0.3, 2.1], max: [0.9, 2.7]}
  R2: {min: [2.1, 0.3], max: [2.7, 0.9]}
spec: "G[20,40] F[0,20] R1 & G[20,40] F[0,20] R2"
