# Broken mission: plastic (μ 0.35) at 40 g cannot hold θ 1 rad under the 0.44 N cap.
# expect: 12:20: steps[2].perch.theta_d_rad 1 rad cannot be held on plastic (μ 0.35) at 0.04 kg: needs T_min 0.470 N > the 0.44 N thrust cap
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
