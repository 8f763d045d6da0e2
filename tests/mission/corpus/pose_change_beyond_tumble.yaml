# Broken mission: a pose change to 1.1 rad (> 60°).
# expect: 11:25: steps[3].pose_change.targets[1].theta_d_rad 1.1 rad reaches the firmware tumble limit (must stay < 60° = 1.047 rad)
world: {wall_x_m: 1.06, friction: rubber}
steps:
  - takeoff: {height_m: 1.0}
  - approach: {target_m: [0.86, 0.0, 1.0]}
  - perch: {theta_d_rad: 1.0}
  - pose_change:
      targets:
        - {theta_d_rad: 0.9, duration_s: 2}
        - {theta_d_rad: 1.1, duration_s: 2}
  - release:
  - land:
