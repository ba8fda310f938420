# Cluttered reach: a three-section cable arm reaches a point on a shelf among twelve
# mixed primitives (boxes, spheres, cylinders, capsules).
#
# The arm stands at the origin pointing up (+z) on a table whose top is 2.5 cm below its
# base. The goal, 0.08 m above a shelf plate at (0.30, 0.15, 0.35), sits in front of the
# shelf's two posts, under a ball and a horizontal rail; a beam crosses in front of the
# shelf, so the arm has to thread between the beam, the rail and the ball. No tip
# direction is asked for. The start is straight (3 x 0.20 m), inside every limit, 7.8 mm
# above the table and at least 5 cm from every other obstacle; the goal is 0.54 m from
# the base (fully extended reach 0.96 m). Planner options are left at their defaults.
version: 1
name: cluttered-reach
robot:
  base: {position: [0, 0, 0]}
  sections:                                      # proximal first
    - length: {min: 0.12, max: 0.32}
      diameter: 0.035
      actuation: {kind: cables, count: 3, offset: 0.013, angle: 0, tension: {min: 0, max: 80}}
      stiffness: {bending: 0.10, axial: 500.0, rest_length: 0.22}
    - length: {min: 0.12, max: 0.32}
      diameter: 0.030
      actuation: {kind: cables, count: 3, offset: 0.011, angle: 40, tension: {min: 0, max: 60}}
      stiffness: {bending: 0.05, axial: 400.0, rest_length: 0.22}
    - length: {min: 0.12, max: 0.32}
      diameter: 0.025
      actuation: {kind: cables, count: 3, offset: 0.009, angle: 80, tension: {min: 0, max: 40}}
      stiffness: {bending: 0.02, axial: 300.0, rest_length: 0.22}
start:
  - {length: 0.20, curvature: 0, direction: 0}
  - {length: 0.20, curvature: 0, direction: 0}
  - {length: 0.20, curvature: 0, direction: 0}
obstacles:
  - {name: table,     kind: box,      size: [1.0, 1.0, 0.05],  position: [0, 0, -0.05]}
  - {name: shelf,     kind: box,      size: [0.30, 0.20, 0.02], position: [0.30, 0.15, 0.35]}
  - {name: post-a,    kind: cylinder, radius: 0.015, length: 0.35, position: [0.44, 0.06, 0.175]}
  - {name: post-b,    kind: cylinder, radius: 0.015, length: 0.35, position: [0.44, 0.24, 0.175]}
  - {name: crate,     kind: box,      size: [0.12, 0.12, 0.12], position: [-0.20, -0.20, 0.06], rpy: [0, 0, 20]}
  - {name: beam,      kind: box,      size: [0.04, 0.40, 0.04], position: [0.18, -0.05, 0.26]}
  - {name: lamp,      kind: sphere,   radius: 0.05,  position: [0.12, -0.15, 0.55]}
  - {name: ball-a,    kind: sphere,   radius: 0.03,  position: [0.26, 0.18, 0.56]}
  - {name: ball-b,    kind: sphere,   radius: 0.035, position: [-0.15, 0.10, 0.30]}
  - {name: rail,      kind: capsule,  radius: 0.012, length: 0.40, position: [0.15, 0.0, 0.72], rpy: [0, 90, 0]}
  - {name: strut,     kind: capsule,  radius: 0.010, length: 0.30, position: [0.0, -0.16, 0.25], rpy: [30, 0, 0]}
  - {name: pipe,      kind: cylinder, radius: 0.020, length: 0.50, position: [-0.10, 0.20, 0.45], rpy: [90, 0, 0]}
goal:
  kind: reach
  position: [0.28, 0.14, 0.44]
  tolerance: 0.005
