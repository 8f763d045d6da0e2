# Broken mission: a pose target with neither pitch nor height.
# expect: 9:11: steps[3].pose_change.targets[0] needs theta_d_rad and/or z_m
steps:
  - takeoff: {height_m: 1.0}
  - approach: {standoff_m: 0.2}
  - perch: {theta_d_rad: 1.0}
  - pose_change:
      targets:
        - {duration_s: 2}
  - release:
  - land:
