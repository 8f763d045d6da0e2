# yaml-language-server: $schema=schema.json
# The paper's case 2: perch at x = 1, y = 0.25, z = 1 m, then change pose while perched:
# pitch 1.0 → 0.9 → 1.0 rad about the stuck bumper tip (rate mode, the hold law follows θ_d).
# Height changes are left out on purpose: up the wall is infeasible at θ ≈ 1 (the thrust
# cap, 0.44 N, cannot lift 40 g against the friction once pitched: T cos θ < mg), and the
# height estimate is not usable on the wall, so a commanded z change would be flown open
# loop; pivoting 1.0 → 0.9 rad about the tip moves the CoM by ≈ 1 cm only, which the
# geometry allows without sliding.
# Units are in the key names: _m metres, _s seconds, _rad radians, _hz hertz, _mps m/s.
name: perch_pose_change
description: Paper case 2 - perch, pitch 1.0 → 0.9 → 1.0 rad on the wall, release.

vehicle:
  mass_kg: 0.032

controller:
  type: chnn

loop:
  rate_hz: 100

transmission:
  mode: event
  threshold: 0.5
  max_interval_s: 0.1

safety:
  geofence:
    x_m: [-1.0, 1.5]
    y_m: [-1.5, 1.5]
    z_m: [0.0, 2.0]
  max_speed_mps: 1.0
  max_tilt_deg: 30
  min_battery_v: 3.2

world:
  profile: paper
  seed: 0
  wall_x_m: 1.06          # perched CoM at x ≈ 1.0 (bumper reach ~0.06 m at 1 rad)
  friction: rubber

steps:
  - takeoff:
      height_m: 1.0
      duration_s: 2.5
  - approach:             # in front of the perch point, well off the wall
      target_m: [0.6, 0.25, 1.0]
      speed_mps: 0.3
      timeout_s: 12
      on_failure: land
  - approach:             # then straight at the wall until the front ToF reads the stand-off:
      standoff_m: 0.25    # the ranger, not the drifting flow estimate, decides how close
      speed_mps: 0.15
      timeout_s: 10
      on_failure: land
  - perch:
      theta_d_rad: 1.0
      ramp_s: 0.1         # θ_d's ramp after the touch: the pivot law's reference; a slower
                          # one loses the first swing and slips down the wall (bench/RESULTS.md, the perch)
      hold_s: 3           # after the perched detection; then the pose changes start
      timeout_s: 40       # not perched and held by then (up to 3 touches): land
      on_failure: land
  - pose_change:          # each target is reached in duration_s and held until the next
      targets:
        - {theta_d_rad: 0.9, duration_s: 3}
        - {theta_d_rad: 1.0, duration_s: 3}
      on_failure: hold    # stay on the wall at the last good pose
  - release:
      duration_s: 1.5
  - land:
      duration_s: 3
