# Broken mission: steps as a mapping.
# expect: 4:3: steps must be a list of steps (e.g. '- hover: {duration_s: 2}'), got a mapping
steps:
  takeoff: {height_m: 1.0}
  land: {}
