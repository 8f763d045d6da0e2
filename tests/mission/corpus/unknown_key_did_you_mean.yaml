# Broken mission: a misspelt parameter.
# expect: 5:7: unknown key 'heigth' in steps[0].takeoff (did you mean 'height_m'?)
steps:
  - takeoff:
      heigth: 1.0
  - land:
