# Broken mission: a 46 g model cannot even hover under the 0.44 N cap (T/W 0.97), let alone perch.
# expect: 12:20: steps[2].perch.theta_d_rad 1 rad: a 0.046 kg vehicle cannot perch on rubber: thrust-to-weight 0.974 < 1.05: cannot fly; cannot hold 1.00 rad at μ 0.80: it needs ≥ 0.372 N to stick and ≈ 0.482 N to balance, cap 0.439 N; cannot pitch up to 1.00 rad about the bumper: the weight's peak moment 0.0298 N m outweighs the cap's and the couple's (T/W 0.97)
world:
  wall_x_m: 1.06
  friction: rubber
vehicle:
  mass_kg: 0.046
steps:
  - takeoff: {height_m: 1.5}
  - approach: {target_m: [0.86, 0.5, 1.5], speed_mps: 0.3}
  - perch:
      theta_d_rad: 1.0
  - release:
  - land:
