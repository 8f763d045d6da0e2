# Broken mission: a negative duration.
# expect: 5:25: steps[1].hover.duration_s must be >= 0, got -1.5
steps:
  - takeoff: {height_m: 1.0}
  - hover: {duration_s: -1.5}
  - land:
