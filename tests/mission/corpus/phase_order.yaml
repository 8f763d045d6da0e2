# Broken mission: pose change before any perch, and no landing.
# expect: 5:3: the mission ends in the free phase: end it with a land step
# expect: 6:5: steps[1]: pose_change cannot follow the free phase (perch first)
steps:
  - takeoff: {height_m: 1.0}
  - pose_change:
      targets: [{theta_d_rad: 0.9, duration_s: 1}]
  - hover: {duration_s: 2}
