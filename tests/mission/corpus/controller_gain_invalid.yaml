# Broken mission: a controller gain load_config refuses.
# expect: 7:12: controller.channels.z.rho must be > 0, got -1.0
controller:
  type: chnn
  channels:
    z:
      rho: -1.0
steps:
  - takeoff: {height_m: 1.0}
  - hover: {duration_s: 2}
  - land:
