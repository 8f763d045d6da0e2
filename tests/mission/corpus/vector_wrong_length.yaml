# Broken mission: a target with two coordinates.
# expect: 5:26: steps[1].approach.target_m must be a list of 3 numbers, got 2 items
steps:
  - takeoff: {height_m: 1.0}
  - approach: {target_m: [0.5, 1.0]}
  - land:
