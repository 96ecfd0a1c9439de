# The loop's floor (README, "The fleet's bound"): a mission satisfied where it starts, so that
# after its first plan a vehicle has nothing to replan (the conjunct settles) and a flight is the
# simulator, the MPC and the recorder alone. Flown by three_hover.yaml, or alone:
#   python -m stl_planner.bench_loop config/fleets/hover_mission.yaml
name: hover_2d
horizon: 50
start: [-1.0, -1.0]
workspace: {min: [-1.5, -1.5], max: [1.5, 1.5]}
limits: {velocity: 0.5, acceleration: 0.25}
regions:
  H1: {min: [-1.4, -1.4], max: [-0.6, -0.6]}
  H2: {min: [0.6, 0.6], max: [1.4, 1.4]}
  H3: {min: [0.6, -1.4], max: [1.4, -0.6]}
spec: "F[0,50] H1 | F[0,50] H2 | F[0,50] H3"
