# Broken mission: an until guard on telemetry that is not offered.
# expect: 5:36: unknown key 'front_range_m' in steps[1].hover.until (did you mean 'front_range_below_m'?)
steps:
  - takeoff: {height_m: 1.0}
  - hover: {duration_s: 2, until: {front_range_m: 0.2}}
  - land:
