# Broken mission: a geofence side with min > max.
# expect: 5:10: safety.geofence.z_m must be [min, max] with min < max, got [2, 0]
safety:
  geofence:
    z_m: [2.0, 0.0]
steps:
  - takeoff: {height_m: 1.0}
  - hover: {duration_s: 2}
  - land:
