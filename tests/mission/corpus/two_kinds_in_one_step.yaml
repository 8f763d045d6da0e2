# Broken mission: two kinds in one list item.
# expect: 5:5: steps[0] has two step kinds ('takeoff' and 'hover'): give each its own list item
steps:
  - takeoff: {height_m: 1.0}
    hover: {duration_s: 2}
  - land:
