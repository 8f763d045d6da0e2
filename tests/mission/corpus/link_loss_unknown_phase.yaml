# Broken mission: a link-loss policy for a phase that does not exist.
# expect: 4:28: unknown key 'flight' in safety.link_loss (expected one of: ground, free, perch)
safety:
  link_loss: {ground: cut, flight: land}
steps:
  - takeoff: {height_m: 1.0}
  - hover: {duration_s: 2}
  - land:
