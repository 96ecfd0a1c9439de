# The shipped fleet's loop without its planning (README, "The fleet's bound"): three vehicles,
# each in a region of hover_mission.yaml from the start, one plan each and then none.
#   python -m stl_planner.bench_loop --fleet config/fleets/three_hover.yaml --planner-executor shared vehicle
separation_m: 0.3
vehicles:
  - {namespace: cf1, mission: hover_mission.yaml, start: [-1.0, -1.0]}
  - {namespace: cf2, mission: hover_mission.yaml, start: [1.0, 1.0]}
  - {namespace: cf3, mission: hover_mission.yaml, start: [1.0, -1.0]}
