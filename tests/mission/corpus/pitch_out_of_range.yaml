# Broken mission: a negative perch pitch.
# expect: 12:20: steps[2].perch.theta_d_rad must be > 0, got -0.5
world:
  wall_x_m: 1.06
  friction: rubber
vehicle:
  mass_kg: 0.032
steps:
  - takeoff: {height_m: 1.5}
  - approach: {target_m: [0.86, 0.5, 1.5], speed_mps: 0.3}
  - perch:
      theta_d_rad: -0.5
  - release:
  - land:
