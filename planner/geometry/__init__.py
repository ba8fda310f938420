"""Geometry: obstacle shapes and their signed distances, the capsule chains that contain the
arm, the FCL collision world, the bound on how far the arm moves between configurations,
polylines and the winding angle of a wrap.
"""
