# Wrap a pole: whole-arm grasp of a horizontal pole by the two distal sections of a
# three-section cable arm (goal kind: wrap).
#
# The pole (radius 5 cm, along y) rests on two stands at 0.19 m height, 10 cm in front of
# the base. Sections 2 and 3 must wind at least 300 deg around it and stay within 4 mm of
# its surface. A configuration that does it: section 1 bends gently towards the pole
# (0.22 m, curvature 2 /m), then sections 2 and 3 (0.166 m each, curvature 16 /m, the
# same plane) follow a circle of radius 62.5 mm about the pole's axis for 305 deg; that
# is within the material limits (kappa d / 2 < 1 - s_min / s), keeps every section
# between 1.5 and 3.5 mm from the pole's surface, and leaves 4.7 mm between the end of
# section 3 and section 1, so the arm does not touch itself. The arm is slim (22, 22 and
# 18 mm) so that it fits around the pole.
# The start is straight (3 x 0.19 m, just below the 0.20 m rest length so that the
# cables are taut under gravity), clear of the pole by more than 4 cm.
version: 1
name: wrap-pole
robot:
  sections:
    - length: {min: 0.10, max: 0.30}
      diameter: 0.022
      actuation: {kind: cables, count: 3, offset: 0.010, tension: {min: 0, max: 60}, guides: 9}
      stiffness: {bending: 0.04, axial: 300.0, rest_length: 0.20}
    - length: {min: 0.10, max: 0.30}
      diameter: 0.022
      actuation: {kind: cables, count: 3, offset: 0.008, angle: 60, tension: {min: 0, max: 40}, guides: 9}
      stiffness: {bending: 0.02, axial: 250.0, rest_length: 0.20}
    - length: {min: 0.10, max: 0.30}
      diameter: 0.018
      actuation: {kind: cables, count: 3, offset: 0.006, angle: 0, tension: {min: 0, max: 30}, guides: 9}
      stiffness: {bending: 0.01, axial: 200.0, rest_length: 0.20}
start:
  - {length: 0.19}
  - {length: 0.19}
  - {length: 0.19}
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
  waypoints: 32
  time_limit: 20
