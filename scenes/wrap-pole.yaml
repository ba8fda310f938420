# Wrap a pole: whole-arm grasp of a horizontal pole by the two distal sections of a
# three-section cable arm (goal kind: wrap).
#
# The pole (radius 5 cm, along y) rests on two stands at 0.19 m height, 10 cm in front of
# the base. Sections 2 and 3 must wind at least 300 deg around it and stay within 4 mm of
# its surface. The arm is slim (22, 22 and 18 mm) so that it fits around the pole.
#
# Stiffness and cables: cables only pull, so a section is never longer than its rest
# length, and the compression k (s0 - s) is what lets its cables bend it: with three
# cables tau_i = F/3 + (2/3) (M/r).e_i >= 0 needs F >= M/r when a cable lies in the
# bending direction (2 M/r when two cables straddle it). So the backbones are stiff
# axially (4000, 3000, 2000 N/m: at the wrap below, shortenings of 16, 14 and 11 mm give
# 62, 43 and 23 N of cable tension), bending is soft (EI 0.02, 0.01, 0.005 N m^2: a 16 /m curl costs
# 0.16 and 0.08 N m), and the rest lengths (0.235, 0.18, 0.18 m) sit just above the
# lengths the wrap needs. The cable patterns are turned (90, 30, 30 deg) so that
# sections 2 and 3 each have a cable on the pole side (+x) and section 1 one on the far
# side (-x): section 1 has to cancel most of the moment of the distal cables that run
# through it.
# Clearance: section 1 joins section 2 where the wrap starts, within the 4 mm gap, and
# must keep the planner's clearance from the pole there, so the clearance is 2 mm here.
#
# A configuration that does it (accepted by verify as a one-waypoint path): section 1
# bends gently towards the pole (0.2194 m, curvature 1.944 /m), then sections 2 and 3
# (0.1658 m at 15.94 /m and 0.1686 m at 16.20 /m, the same plane, phi = 0) follow the
# pole's surface for 308 deg, 1.0 to 3.0 mm from it, with section 1 2.8 mm away; it is
# held with at most 16.6 N per cable and lies within the material limits.
# (The planner's IK does not find it yet: see tests/planner/test_ik.py.)
# The start is straight (0.225, 0.17 and 0.17 m, just below the rest lengths so that the
# cables are taut), clear of the pole by more than 4 cm.
version: 1
name: wrap-pole
robot:
  sections:
    - length: {min: 0.10, max: 0.30}
      diameter: 0.022
      actuation: {kind: cables, count: 3, offset: 0.010, angle: 90, tension: {min: 0, max: 60}, guides: 9}
      stiffness: {bending: 0.02, axial: 4000.0, rest_length: 0.235}
    - length: {min: 0.10, max: 0.30}
      diameter: 0.022
      actuation: {kind: cables, count: 3, offset: 0.008, angle: 30, tension: {min: 0, max: 40}, guides: 9}
      stiffness: {bending: 0.01, axial: 3000.0, rest_length: 0.18}
    - length: {min: 0.10, max: 0.30}
      diameter: 0.018
      actuation: {kind: cables, count: 3, offset: 0.006, angle: 30, tension: {min: 0, max: 30}, guides: 9}
      stiffness: {bending: 0.005, axial: 2000.0, rest_length: 0.18}
start:
  - {length: 0.225}
  - {length: 0.17}
  - {length: 0.17}
obstacles:
  - {name: pole,    kind: cylinder, radius: 0.05, length: 0.40, position: [0.104, 0, 0.186], rpy: [90, 0, 0]}
  - {name: stand-a, kind: box, size: [0.04, 0.04, 0.186], position: [0.104, -0.22, 0.093]}
  - {name: stand-b, kind: box, size: [0.04, 0.04, 0.186], position: [0.104,  0.22, 0.093]}
goal:
  kind: wrap
  object: pole
  sections: [2, 3]
  angle: 300            # deg, about the pole's axis
  gap: 0.004            # m from the pole's surface
planner:
  clearance: 0.002      # m; below the gap (see above)
  waypoints: 32
  time_limit: 20
