# yaml-language-server: $schema=schema.json
# A first flight: take off to 0.5 m, hover for 5 s, land.
# Check it with `groundstation check missions/hover.yaml`, fly it with
# `groundstation fly missions/hover.yaml` (sim:// unless --uri says otherwise).
# Units are in the key names: _m metres, _s seconds, _hz hertz, _mps m/s, _v volts.
name: hover
description: First flight - takeoff to 0.5 m, hover 5 s, land.

loop:
  rate_hz: 100            # the host control loop

safety:
  geofence:               # the box the drone must stay in, metres
    x_m: [-1.0, 1.0]
    y_m: [-1.0, 1.0]
    z_m: [0.0, 1.5]
  max_speed_mps: 1.0
  max_tilt_deg: 25        # outside the perch
  min_battery_v: 3.3      # land below this
  link_loss: {ground: cut, free: land, perch: hold}

steps:                    # run in order; each item names one step kind
  - takeoff:
      height_m: 0.5
      duration_s: 2.0
      timeout_s: 6        # if not at 0.5 m by then ...
      on_failure: land    # ... land where it is
  - hover:
      duration_s: 5
  - land:
      duration_s: 3
