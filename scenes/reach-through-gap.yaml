# Reach through a gap: the example of the scene format's contract
# (shared/docs/scene-format.md, version 1), unchanged apart from these comments and,
# for statics, section 2's axial stiffness and rest length (300 N/m, 0.20 m in the
# contract's text; here 3000 N/m, 0.24 m) and its start length (0.19 m there, 0.23 m
# here). Why: cables only pull, so section 2 (no chamber) can only be shorter than its
# rest length, and bending it needs a total compression k (s0 - s) of at least its
# bending moment over the cable offset; with 300 N/m and 0.20 m no held configuration
# reaches the goal (the nearest one would need a cable to push). With the stiff
# backbone a goal configuration that verify accepts is 0.2224 m at 3.752 /m and
# 0.2390 m at 2.444 /m, both bent towards +x (tip 1.3 mm from the goal, 8.7 deg off the
# asked direction, 5.2 mm from the ball).
#
# A two-section cable-driven arm stands at the origin, pointing up (+z). Two thin walls
# at x = 0.1 m leave a 0.10 m vertical slot at y = 0; the goal at (0.30, 0, 0.30) lies
# behind the slot, and the tip must arrive pointing along +x (within 10 deg). A ball sits
# just above the goal, a pole lies below it, and a mesh rock (scenes/meshes/rock.stl,
# modelled in centimetres, hence scale 0.01) lies on the ground to the side.
# The start is straight (0.20 m + 0.23 m), inside the limits, and clear of everything;
# the goal is about 0.42 m from the base, well inside the 0.60 m fully extended arm.
#
# Check it with:  tentacle check scenes/reach-through-gap.yaml
version: 1
name: reach-through-gap
robot:
  base: {position: [0, 0, 0], rpy: [0, 0, 0]}
  sections:                      # proximal first
    - length: {min: 0.10, max: 0.30}   # material limits s_l, s_m of eqs. (2)-(4)
      diameter: 0.04                   # outer diameter d of eqs. (2)-(4)
      actuation:
        kind: cables                   # cables | chambers
        count: 3                       # 3 (at 90, 210, 330 deg) or 4 (at 0, 90, 180, 270 deg)
        offset: 0.015                  # radial distance of cables from the backbone
        angle: 0                       # rotation of this section's cable pattern about z (deg)
        guides: 7                      # cable guides per section; omit for the continuous model
        tension: {min: 0.0, max: 60.0} # newtons; min >= 0: cables only pull
        length: {min: 0.08, max: 0.34} # optional per-actuator length limits
      stiffness: {bending: 0.08, axial: 400.0, rest_length: 0.20}  # EI [N m^2], k [N/m], s0 [m]
      pressure: {min: 0, max: 150000, area: 0.0006}  # optional central chamber [Pa, m^2]
      mass: 0.12                       # optional, kg, spread along the section
    - length: {min: 0.10, max: 0.30}
      diameter: 0.03
      actuation: {kind: cables, count: 3, offset: 0.011, angle: 60, tension: {min: 0, max: 40}}
      stiffness: {bending: 0.03, axial: 3000.0, rest_length: 0.24}
start:                           # one entry per section, proximal first
  - {length: 0.20, curvature: 0.0, direction: 0}       # s [m], kappa [1/m], phi [deg]
  - {length: 0.23, curvature: 0.0, direction: 0}       # below rest: its cables hold it up
gravity: [0, 0, -9.81]           # optional; omit for a weightless (horizontal-plane) model
payload: {mass: 0.05}            # optional, at the tip
obstacles:
  - {name: wall-left,  kind: box, size: [0.05, 0.30, 0.60], position: [0.10, -0.20, 0.30]}
  - {name: wall-right, kind: box, size: [0.05, 0.30, 0.60], position: [0.10,  0.20, 0.30]}
  - {name: ball, kind: sphere, radius: 0.04, position: [0.25, 0.0, 0.35]}
  - {name: pole, kind: cylinder, radius: 0.02, length: 0.5, position: [0.3, 0.1, 0.2], rpy: [90, 0, 0]}
  - {name: bar,  kind: capsule,  radius: 0.015, length: 0.3, position: [0.0, 0.25, 0.4]}
  - {name: rock, kind: mesh, file: meshes/rock.stl, scale: 0.01, position: [0.3, -0.1, 0.0]}
goal:
  kind: reach
  position: [0.30, 0.0, 0.30]
  tolerance: 0.005               # metres
  direction: [1, 0, 0]           # optional: tip tangent, within direction_tolerance (deg)
  direction_tolerance: 10
planner:                         # all optional
  clearance: 0.005               # minimum surface-to-surface distance kept from obstacles
  waypoints: 24
  seed: 0
  time_limit: 10                 # seconds, wall clock, whole plan
