# Broken mission: a local YAML tag, never constructed.
# expect: 5:25: YAML tag '!seconds' is not allowed (only plain YAML)
steps:
  - takeoff: {height_m: 1.0}
  - hover: {duration_s: !seconds 2}
  - land:
