# yaml-language-server: $schema=schema.json
# The paper's case 1: perch on the wall at x = 1, y = 0.5, z = 1.5 m with θ_d = 1 rad.
# Frames (docs/frames.md): x toward the wall, y left, z up; θ > 0 nose toward the wall.
# Units are in the key names: _m metres, _s seconds, _rad radians, _deg degrees, _hz hertz,
# _mps m/s, _kg kilograms, _v volts.
name: perch_fixed
description: Paper case 1 - approach the wall, perch at θ_d = 1 rad for 5 s, release, land.

vehicle:                  # the controller's nominal model (the simulator has its own truth)
  mass_kg: 0.032

controller:               # validated by controllers.load_config; see controllers/config.py
  type: chnn

loop:
  rate_hz: 100

transmission:             # the paper's event-triggered sending
  mode: event
  threshold: 0.5          # send when the command changed by more than this (deg or % thrust)
  max_interval_s: 0.1     # and at least this often (the firmware watchdog is 0.5 s)

safety:
  geofence:
    x_m: [-1.0, 1.5]
    y_m: [-1.5, 1.5]
    z_m: [0.0, 2.5]
  max_speed_mps: 1.0
  max_tilt_deg: 30        # outside the perch; the perch is bounded by the 60° tumble rule
  min_battery_v: 3.2
  link_loss: {ground: cut, free: land, perch: hold}

world:                    # the fake Crazyflie only (sim://); ignored on hardware
  profile: paper
  seed: 0
  wall_x_m: 1.06          # bumper reach at 1 rad is ~0.06 m: the perched CoM sits at x ≈ 1.0
  friction: rubber        # μ_s 0.8: plenty at 32 g (T_min ≈ 0.26 N, cap 0.44 N)

steps:
  - takeoff:
      height_m: 1.5
      duration_s: 3
  - approach:             # in front of the perch point, well off the wall
      target_m: [0.6, 0.5, 1.5]
      speed_mps: 0.3
      timeout_s: 12
      on_failure: land
  - approach:             # then straight at the wall until the front ToF reads the stand-off:
      standoff_m: 0.25    # the ranger, not the drifting flow estimate, decides how close
      speed_mps: 0.15
      timeout_s: 10
      on_failure: land
  - perch:
      theta_d_rad: 1.0    # 57°: below the firmware's 60° tumble limit
      ramp_s: 0.1         # θ_d's ramp after the touch: the pivot law's reference; a slower
                          # one loses the first swing and slips down the wall (bench/RESULTS.md, the perch)
      hold_s: 5           # the step waits for the perched detection (contact, still,
                          # pitch settled), then holds this long; no `until:` here, it
                          # would end the step the moment it is perched
      timeout_s: 40       # not perched and held by then (up to 3 touches): land
      on_failure: land
  - release:
      duration_s: 1.5
  - land:
      duration_s: 3
