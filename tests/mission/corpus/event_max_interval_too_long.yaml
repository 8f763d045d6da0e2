# Broken mission: event transmission that would starve the 0.5 s watchdog.
# expect: 5:19: transmission.max_interval_s must be <= 0.25, got 0.4
transmission:
  mode: event
  max_interval_s: 0.4
steps:
  - takeoff: {height_m: 1.0}
  - hover: {duration_s: 2}
  - land:
