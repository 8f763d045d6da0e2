# Broken mission: a misspelt step kind.
# expect: 5:5: unknown step kind 'hoover' in steps[1] (did you mean 'hover'?)
steps:
  - takeoff: {height_m: 1.0}
  - hoover: {duration_s: 2}
  - land:
