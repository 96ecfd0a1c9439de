# Three Crazyflies fly the 2D Many-Target mission in one world (issue 12): the same regions and
# the shared obstacle O, each vehicle from its own corner of the workspace, every planner keeping
# separation_m from the other two vehicles' plans.
#   stl-mission --fleet config/fleets/three_many_target.yaml --bag runs/fleet --report runs/fleet.json
separation_m: 0.3
vehicles:
  - {namespace: cf1, mission: many_target_2d, start: [-1.5, -1.5]}
  - {namespace: cf2, mission: many_target_2d, start: [1.5, 1.5]}
  - {namespace: cf3, mission: many_target_2d, start: [1.5, -1.5]}
