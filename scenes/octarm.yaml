# OctArm: a three-section pneumatic arm (OctArm-like dimensions, after the Clemson /
# Penn State OctArm family), driven by chambers (actuation kind: chambers) that only
# push: three chamber groups per section at 120 deg, pressure 0 to 550 kPa each.
#
# The arm is mounted horizontally on a vehicle: its base is 0.5 m above the ground and
# points along +x (rpy [0, 90, 0] turns the base's +z onto world +x). Sections taper
# from 9 to 5 cm in diameter and extend by 50 % (0.28-0.42, 0.26-0.39, 0.24-0.36 m).
# A low wall stands 0.6 m in front; the goal is behind it, 0.15 m above the ground, so
# the arm reaches over the wall and bends down, carrying a 0.1 kg payload under gravity.
# The start is straight and extended (0.38 + 0.34 + 0.29 m): held level against gravity,
# which takes pressure (the lower chambers push harder), and every chamber pressure adds
# axial force, so a straight arm at rest length cannot be held -- `tentacle kin` shows it.
version: 1
name: octarm
robot:
  base: {position: [0, 0, 0.5], rpy: [0, 90, 0]}
  sections:
    - length: {min: 0.28, max: 0.42}
      diameter: 0.090
      actuation:
        kind: chambers
        count: 3
        offset: 0.028
        pressure: {min: 0, max: 550000, area: 0.0008}   # Pa, m^2 (per chamber group)
      stiffness: {bending: 2.5, axial: 3000.0, rest_length: 0.30}
      mass: 0.6
    - length: {min: 0.26, max: 0.39}
      diameter: 0.070
      actuation: {kind: chambers, count: 3, offset: 0.022, angle: 0,
                  pressure: {min: 0, max: 550000, area: 0.0005}}
      stiffness: {bending: 1.2, axial: 2000.0, rest_length: 0.28}
      mass: 0.4
    - length: {min: 0.24, max: 0.36}
      diameter: 0.050
      actuation: {kind: chambers, count: 3, offset: 0.016, angle: 0,
                  pressure: {min: 0, max: 550000, area: 0.0003}}
      stiffness: {bending: 0.5, axial: 1500.0, rest_length: 0.26}
      mass: 0.2
start:
  - {length: 0.38, curvature: 0, direction: 0}
  - {length: 0.34, curvature: 0, direction: 0}
  - {length: 0.29, curvature: 0, direction: 0}
gravity: [0, 0, -9.81]
payload: {mass: 0.1}
obstacles:
  - {name: ground, kind: box, size: [3.0, 3.0, 0.1], position: [0.8, 0, -0.05]}
  - {name: vehicle, kind: box, size: [0.5, 0.4, 0.4], position: [-0.3, 0, 0.25]}
  - {name: wall, kind: box, size: [0.06, 0.8, 0.25], position: [0.60, 0, 0.125]}
  - {name: barrel, kind: cylinder, radius: 0.12, length: 0.40, position: [1.05, -0.35, 0.20]}
goal:
  kind: reach
  position: [0.85, 0.10, 0.15]
  tolerance: 0.01
planner:
  clearance: 0.01
  waypoints: 24
  time_limit: 20
