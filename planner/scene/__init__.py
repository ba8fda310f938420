"""Scenes: the robot, obstacles, goal and options a user writes in YAML (format v1).

:mod:`planner.scene.model` holds the immutable scene description and the loader,
:mod:`planner.scene.reader` the line-numbered YAML reader, :mod:`planner.scene.schema` the
JSON Schema of the format and :mod:`planner.scene.mesh` the mesh obstacles.
"""
