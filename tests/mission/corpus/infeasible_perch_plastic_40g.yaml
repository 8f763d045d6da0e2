# Broken mission: plastic (μ 0.35) at 40 g: holding θ 1 rad needs more thrust to stick than the 0.44 N cap.
# expect: 12:20: steps[2].perch.theta_d_rad 1 rad: a 0.04 kg vehicle cannot perch on plastic: cannot hold 1.00 rad at μ 0.35: it needs ≥ 0.470 N to stick and ≈ 0.419 N to balance, cap 0.439 N
world:
  wall_x_m: 1.06
  friction: plastic
vehicle:
  mass_kg: 0.040
steps:
  - takeoff: {height_m: 1.5}
  - approach: {target_m: [0.86, 0.5, 1.5], speed_mps: 0.3}
  - perch:
      theta_d_rad: 1.0
  - release:
  - land:
