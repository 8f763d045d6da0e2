# Broken mission: a friction profile that does not exist.
# expect: 4:13: world.friction: unknown friction 'rubbr' (expected rubber, plastic, wet or a number μ_s) (did you mean 'rubber'?)
world:
  friction: rubbr
steps:
  - takeoff: {height_m: 1.0}
  - hover: {duration_s: 2}
  - land:
