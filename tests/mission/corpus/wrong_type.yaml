# Broken mission: a string where a number belongs.
# expect: 5:25: steps[1].hover.duration_s must be a number, got 'two'
steps:
  - takeoff: {height_m: 1.0}
  - hover: {duration_s: two}
  - land:
