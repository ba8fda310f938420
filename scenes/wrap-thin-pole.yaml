# Wrap a pole as thin as the arm: sections 2 and 3 of a three-section cable arm, 20 mm
# thick, wind round a horizontal pole of 20 mm diameter (goal kind: wrap).
#
# The pole (radius 1 cm, along y) rests on two stands at 0.147 m height, 5 cm in front of
# the base. Sections 2 and 3 must wind at least 250 deg around it and stay within 4 mm of
# its surface: their backbones lie on a circle of about 21.5 mm radius, a curvature near
# 46.5 /m, at which a 20 mm section's outer fibre is 47 % longer than its backbone and its
# inner fibre 47 % shorter. So the wrapping sections are short (20-200 mm material limits;
# about 50 mm each at the wrap) and soft in bending (EI 0.002 and 0.001 N m^2: bending
# moments of 0.093 and 0.047 N m at the wrap), and their rest lengths (0.068 and 0.062 m)
# sit 18 and 12 mm above the lengths the wrap needs, so that the axial compression keeps
# the cables taut. Section 1 bends gently towards the pole (0.16 m at 2.5 /m) and carries
# the distal cables' tension.
#
# The winding is kept below a turn for a reason the planner does not check: it does not
# test the sections against each other. A planar wrap on this circle whose tip winds
# beyond about 270 deg comes back within a section's thickness of section 1, where it
# leads in; at 265 deg the two backbones stay 22.8 mm apart (20 mm needed).
#
# A configuration that does it (verify accepts it as a one-waypoint path from itself):
# section 1 at (0.16 m, 2.5 /m), sections 2 and 3 at 0.04972 m and 46.51 /m each, all in
# the plane phi = 0, 1.5 mm from the pole's surface for 265 deg; it is held with at most
# 13.5 N per cable (section 1's), 7.3 and 8.4 N on the pole-side cables of sections 2 and
# 3 and about 0.6 N on their others, and lies within the material limits. The pole's axis
# passes through that circle's centre.
# The start is straight (0.17, 0.066 and 0.060 m, just below the rest lengths so that the
# cables are taut), 3 cm from the pole.
version: 1
name: wrap-thin-pole
robot:
  sections:
    - length: {min: 0.08, max: 0.25}
      diameter: 0.020
      actuation: {kind: cables, count: 3, offset: 0.008, angle: 90, tension: {min: 0, max: 60}, guides: 9}
      stiffness: {bending: 0.02, axial: 4000.0, rest_length: 0.172}
    - length: {min: 0.02, max: 0.20}
      diameter: 0.020
      actuation: {kind: cables, count: 3, offset: 0.007, angle: 30, tension: {min: 0, max: 40}, guides: 9}
      stiffness: {bending: 0.002, axial: 1000.0, rest_length: 0.068}
    - length: {min: 0.02, max: 0.20}
      diameter: 0.020
      actuation: {kind: cables, count: 3, offset: 0.006, angle: 30, tension: {min: 0, max: 30}, guides: 9}
      stiffness: {bending: 0.001, axial: 800.0, rest_length: 0.062}
start:
  - {length: 0.170}
  - {length: 0.066}
  - {length: 0.060}
obstacles:
  - {name: pole,    kind: cylinder, radius: 0.010, length: 0.30, position: [0.0513784, 0, 0.1473948], rpy: [0, 90, 90]}
  - {name: stand-a, kind: box, size: [0.02, 0.02, 0.137395], position: [0.0513784, -0.13, 0.0686975]}
  - {name: stand-b, kind: box, size: [0.02, 0.02, 0.137395], position: [0.0513784,  0.13, 0.0686975]}
goal:
  kind: wrap
  object: pole
  sections: [2, 3]
  angle: 250            # deg, about the pole's axis
  gap: 0.004            # m from the pole's surface
planner:
  clearance: 0.001      # m; below the gap and the 1.5 mm at which section 1 joins the wrap
  waypoints: 32
  time_limit: 20
