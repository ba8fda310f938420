"""Geometry: obstacle shapes and their signed distances, the capsule chains that contain the
arm, the FCL collision world, the bound on how far the arm moves between configurations,
polylines and the winding angle of a wrap.

The collision world (:mod:`~planner.geometry.world`, its public interface) is a thin shell
over a functional core: FCL objects (:mod:`~planner.geometry.fcl_objects`), the broad phase
(:mod:`~planner.geometry.broadphase`), overlaps and their depth
(:mod:`~planner.geometry.penetration`), the nearest separated pair
(:mod:`~planner.geometry.separation`), a deferred clearance's lower bound
(:mod:`~planner.geometry.lower_bound`) and the results (:mod:`~planner.geometry.results`).
"""
