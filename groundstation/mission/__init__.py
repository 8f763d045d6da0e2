"""Missions as data: the mission YAML, its validation with ``file:line:col`` errors, and the
executor that turns its steps into references."""
