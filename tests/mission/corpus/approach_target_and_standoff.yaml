# Broken mission: approach with both a target and a standoff.
# expect: 5:15: steps[1].approach needs exactly one of target_m or standoff_m (got both)
steps:
  - takeoff: {height_m: 1.0}
  - approach: {target_m: [0.5, 0.0, 1.0], standoff_m: 0.2}
  - land:
