# Broken mission: an approach target outside the geofence.
# expect: 7:26: steps[1].approach.target_m [0.5, 1.2, 1] is outside the geofence x [-1.0, 1.0] y [-1.0, 1.0] z [0.0, 2.0]
safety:
  geofence: {x_m: [-1.0, 1.0], y_m: [-1.0, 1.0], z_m: [0.0, 2.0]}
steps:
  - takeoff: {height_m: 1.0}
  - approach: {target_m: [0.5, 1.2, 1.0]}
  - land:
