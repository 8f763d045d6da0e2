# Broken mission: a timeout the step can never meet.
# expect: 5:39: steps[1].hover.timeout_s 3 s is shorter than the step's planned 5 s: it would always fail
steps:
  - takeoff: {height_m: 1.0}
  - hover: {duration_s: 5, timeout_s: 3}
  - land:
