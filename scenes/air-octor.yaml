# Air-Octor: the two-section cable-and-pneumatic trunk of the seed paper (McMahan, Jones
# & Walker, "Robotic Manipulators Inspired by Cephalopod Limbs").
#
# Written in centimetres (units: {length: cm}) like the paper's figures: every length
# and curvature below is in cm and 1/cm; stiffness, areas, pressures, tensions and
# masses stay SI. Each section has three cables at 120 deg (cable 1 on +y) with the
# distal pattern turned 60 deg, and a pressurised central chamber as its backbone. The
# whole trunk is ~10 cm fully retracted and extends 5:1: each section 5 cm to 25 cm, so
# 10 cm to 50 cm in total. With d = 4 cm the material limits (eqs. 2-4) allow at most
# kappa = 1/3 1/cm, at s = 15 cm (as in the paper's Figure 10, scaled).
# Stiffness and pressure: cables only pull and the central chamber only pushes, so a
# section longer than its 15 cm rest length is held by the chamber (P A >= k (s - s0) +
# the cable tensions) and a bend needs enough of that compression (with three cables
# tau_i = F/3 + (2/3) (M/r).e_i >= 0). Bending stiffness EI = 0.02 N m^2 (a soft 4 cm
# trunk) lets the cables reach the material limit (1/3 1/cm: M/r = 42 N < 80 N); the
# chambers go to 200 kPa (90 N on 4.5 cm^2), which the goal needs: with 100 kPa and EI
# 0.05 the best tip direction was 32.6 deg off. A goal configuration that verify accepts
# (the planner's IK): 22.2 cm at 0.041 1/cm and 21.9 cm at 0.056 1/cm, both bent towards
# +x, tip 12 deg off the asked direction, chambers at 121 and 43 kPa, cables <= 22 N
# (the straight line to it from the start passes through the ball: a plan must go
# round it; statics and limits hold all along it).
# The start is straight at mid length (15 + 15 cm), held by the chambers alone (5.3 and
# 2.1 kPa against gravity). The goal, 30 cm out to the side and
# 20 cm up, is past a block, under a ball, with the tip pointing down-and-out.
version: 1
name: air-octor
units: {length: cm}
robot:
  base: {position: [0, 0, 0], rpy: [0, 0, 0]}
  sections:
    - length: {min: 5, max: 25}
      diameter: 4
      actuation:
        kind: cables
        count: 3
        offset: 1.6
        angle: 0
        guides: 4
        tension: {min: 0, max: 80}        # N
      stiffness: {bending: 0.02, axial: 200.0, rest_length: 15}  # N m^2, N/m, cm
      pressure: {min: 0, max: 200000, area: 0.00045}              # Pa, m^2
      mass: 0.15                                                  # kg
    - length: {min: 5, max: 25}
      diameter: 4
      actuation: {kind: cables, count: 3, offset: 1.6, angle: 60, guides: 4, tension: {min: 0, max: 80}}
      stiffness: {bending: 0.02, axial: 200.0, rest_length: 15}
      pressure: {min: 0, max: 200000, area: 0.00045}
      mass: 0.15
start:
  - {length: 15, curvature: 0, direction: 0}     # cm, 1/cm, deg
  - {length: 15, curvature: 0, direction: 0}
gravity: [0, 0, -9.81]                           # m/s^2 (not a length: not scaled)
payload: {mass: 0.02}
obstacles:
  - {name: block, kind: box,    size: [6, 20, 12], position: [15, 0, 6]}
  - {name: ball,  kind: sphere, radius: 4,         position: [22, -2, 32]}
  - {name: post,  kind: cylinder, radius: 1.5, length: 40, position: [-12, 8, 20]}
goal:
  kind: reach
  position: [30, 0, 20]                          # cm
  tolerance: 0.5                                 # cm
  direction: [1, 0, -1]
  direction_tolerance: 20                        # deg
planner:
  clearance: 0.5                                 # cm
