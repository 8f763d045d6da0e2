# Broken mission: several mistakes at once: all are reported.
# expect: 10:12: vehicle.mass_kg must be a number, got 'heavy'
# expect: 11:17: loop.rate_hz must be >= 10, got 5
# expect: 12:1: unknown key 'safty' at the top level (did you mean 'safety'?)
# expect: 14:25: steps[0].takeoff.height_m 3 m is outside the geofence z [0.0, 2.5]
# expect: 15:25: steps[1].hover.duration_s must be >= 0, got -2
# expect: 15:29: unknown key 'timout_s' in steps[1].hover (did you mean 'timeout_s'?)
name: several
vehicle:
  mass_kg: heavy
loop: {rate_hz: 5}
safty: {}
steps:
  - takeoff: {height_m: 3.0}
  - hover: {duration_s: -2, timout_s: 3}
  - land:
