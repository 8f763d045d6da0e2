# Broken mission: a python object tag, never constructed.
# expect: 3:7: YAML tag 'tag:yaml.org,2002:python/object/apply:os.system' is not allowed (only plain YAML)
name: !!python/object/apply:os.system ['echo hi']
steps:
  - takeoff: {height_m: 1.0}
  - hover: {duration_s: 2}
  - land:
