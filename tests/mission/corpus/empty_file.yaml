# Broken mission: only comments.
# expect: 1:1: the mission file is empty (expected a mapping with 'steps')
