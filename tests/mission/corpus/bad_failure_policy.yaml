# Broken mission: a failure policy that does not exist.
# expect: 5:54: steps[1].hover.on_failure must be one of hold, land, cut, abort, got 'lnad' (did you mean 'land'?)
steps:
  - takeoff: {height_m: 1.0}
  - hover: {duration_s: 2, timeout_s: 4, on_failure: lnad}
  - land:
