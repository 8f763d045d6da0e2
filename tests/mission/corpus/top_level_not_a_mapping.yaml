# Broken mission: a list at the top level.
# expect: 3:1: the mission must be a mapping, got a list
- takeoff: {height_m: 1.0}
- land:
