# Broken mission: hover without its duration.
# expect: 5:12: missing required key 'duration_s' in steps[1].hover
steps:
  - takeoff: {height_m: 1.0}
  - hover: {timeout_s: 5}
  - land:
