# Broken mission: θ_d 1.03 rad (59°) is under the firmware's 60° but over the perch's 58° tilt limit.
# expect: 12:20: steps[2].perch.theta_d_rad 1.03 rad: a 0.032 kg vehicle cannot perch on rubber: θ_d 59.0° is at or beyond the 58.0° tilt limit
world:
  wall_x_m: 1.06
  friction: rubber
vehicle:
  mass_kg: 0.032
steps:
  - takeoff: {height_m: 1.5}
  - approach: {target_m: [0.86, 0.5, 1.5], speed_mps: 0.3}
  - perch:
      theta_d_rad: 1.03
  - release:
  - land:
