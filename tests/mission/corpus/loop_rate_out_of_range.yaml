# Broken mission: a loop rate the link cannot carry.
# expect: 4:12: loop.rate_hz must be <= 500, got 2000
loop:
  rate_hz: 2000
steps:
  - takeoff: {height_m: 1.0}
  - hover: {duration_s: 2}
  - land:
