# Cluttered reach: a three-section cable arm reaches a point on a shelf among twelve
# mixed primitives (boxes, spheres, cylinders, capsules).
#
# The arm stands at the origin pointing up (+z) on a table whose top is 2.5 cm below its
# base. The goal, 0.08 m above a shelf plate at (0.30, 0.15, 0.35), sits in front of the
# shelf's two posts, under a ball and a horizontal rail; a beam crosses in front of the
# shelf, so the arm has to thread between the beam, the rail and the ball. No tip
# direction is asked for. Planner options are left at their defaults.
#
# Stiffness: a tendon-driven arm with stiff axial backbones (4000, 3000, 2000 N/m) and
# moderate bending stiffness (EI 0.04, 0.02, 0.01 N m^2 for 35, 30 and 25 mm). Cables only
# pull, so a section is never longer than its rest length (0.24 m) and the compression
# k (s0 - s) is what lets its cables bend it (tau_i = F/3 + (2/3) (M/r).e_i >= 0). With
# these values a shortening of 1-3 cm gives the 18-120 N of cable tension that bends the
# sections by 4-5 /m, inside the 80 / 60 / 40 N tension limits; with soft springs (300-500 N/m) and
# EI 0.1 / 0.05 / 0.02 the goal was statically unreachable. A goal configuration that
# verify accepts (found by the planner's IK): lengths 0.210, 0.224, 0.231 m, curvatures
# 4.2, 4.9, 4.6 /m (held with at most 36 N), and the straight line to it from the start
# is accepted too.
# The start is straight (3 x 0.22 m, 2 cm below rest, held by 6.7-13.3 N per cable),
# inside every limit, 7.5 mm above the table and at least 3.5 cm from every other
# obstacle (3.5 cm below the rail); the goal is 0.54 m from the base (fully extended
# reach 0.96 m).
version: 1
name: cluttered-reach
robot:
  base: {position: [0, 0, 0]}
  sections:                                      # proximal first
    - length: {min: 0.12, max: 0.32}
      diameter: 0.035
      actuation: {kind: cables, count: 3, offset: 0.013, angle: 0, tension: {min: 0, max: 80}}
      stiffness: {bending: 0.04, axial: 4000.0, rest_length: 0.24}
    - length: {min: 0.12, max: 0.32}
      diameter: 0.030
      actuation: {kind: cables, count: 3, offset: 0.011, angle: 40, tension: {min: 0, max: 60}}
      stiffness: {bending: 0.02, axial: 3000.0, rest_length: 0.24}
    - length: {min: 0.12, max: 0.32}
      diameter: 0.025
      actuation: {kind: cables, count: 3, offset: 0.009, angle: 80, tension: {min: 0, max: 40}}
      stiffness: {bending: 0.01, axial: 2000.0, rest_length: 0.24}
start:
  - {length: 0.22, curvature: 0, direction: 0}
  - {length: 0.22, curvature: 0, direction: 0}
  - {length: 0.22, curvature: 0, direction: 0}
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
