"""The applications: everything a person runs, on top of both sides.

``team_runtime.apps`` is the one layer that may import ``field_server`` and
``robot_agent`` (and the foundation below them).  Nothing in the foundation,
the field server or the agent imports it; ``tests/test_layers.py`` checks that
on every module's syntax tree.  See ``docs/design.md`` (Layers).
"""
