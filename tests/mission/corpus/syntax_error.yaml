# Broken mission: a YAML syntax error (unclosed flow mapping).
# expect: 5:9: YAML syntax error: expected ',' or '}', but got ':' (while parsing a flow mapping at line 4)
steps:
  - takeoff: {height_m: 1.0
  - land:
