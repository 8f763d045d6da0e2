# Broken mission: the same key twice.
# expect: 6:7: duplicate key 'height_m' (first at line 5)
steps:
  - takeoff:
      height_m: 1.0
      height_m: 1.2
  - land:
