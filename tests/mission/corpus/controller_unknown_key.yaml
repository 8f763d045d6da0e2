# Broken mission: a controller key load_config does not know.
# expect: 6:5: controller.limits.max_tilt is not a known key (expected one of: max_tilt_deg, max_tilt_rate_dps, min_thrust_n, max_thrust_n)
controller:
  type: chnn
  limits:
    max_tilt: 20
steps:
  - takeoff: {height_m: 1.0}
  - hover: {duration_s: 2}
  - land:
