# Broken mission: numbers too big to be real.
# expect: 6:12: loop.rate_hz must be a finite number, got inf
# expect: 8:9: world.seed must be <= 4294967295, got 1.235e+38
# expect: 9:13: world.gust_mps must be a finite number, got inf
loop:
  rate_hz: 1.0e+999
world:
  seed: 123456789012345678901234567890123456789
  gust_mps: .inf
steps:
  - takeoff: {height_m: 1.0}
  - hover: {duration_s: 2}
  - land:
