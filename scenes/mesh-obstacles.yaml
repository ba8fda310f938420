# Mesh obstacles: thread the tip through a ring, past a rock and a pipe.
#
# Every obstacle here is a closed triangle mesh made by scenes/make_meshes.py (rerun it to
# rebuild scenes/meshes/): a torus ring.ply (PLY, metres, hole radius 52 mm), a lumpy
# rock.stl (STL, modelled in centimetres, hence scale 0.01) on the ground, and a
# thick-walled pipe.obj (OBJ, metres) lying along y. Paths are relative to this file.
# The ring stands upright at x = 0.2 m, tilted 24 deg back, on the arc that a single
# bend would follow from the base to the goal; the tip must come out through it and
# arrive at (0.32, 0, 0.30) pointing along +x (within 15 deg).
# The arm has two sections of four cables each (the distal pattern turned 45 deg).
# Stiffness: cables only pull, so a section (no chamber) is never longer than its rest
# length; the goal is 0.44 m from the base, beyond the 0.40 m that two 0.20 m rest
# lengths allowed, so the rest lengths are 0.26 m. The backbones are stiff axially (4000
# and 3000 N/m): bending needs a compression k (s0 - s) of at least the bending moment
# over the cable offset, and a shortening of 1-1.5 cm gives it; EI (0.03, 0.015 N m^2) is
# that of slim 35 / 30 mm arms. A goal configuration that verify accepts: 0.2466 m at
# 3.166 /m and 0.2502 m at 3.696 /m, both bent towards +x, through the ring, tip 7.7 deg
# off +x, 18 mm from every mesh, cables <= 15 N (the straight line to it from the start
# cuts through the ring's rim: a plan has to thread it; statics and limits hold along it).
# Its straight start (0.25 + 0.25 m, 1 cm below rest) is inside the limits and 11 cm or
# more from every mesh.
# Plan it with more obstacle slots: `tentacle plan scenes/mesh-obstacles.yaml --slots 8`
# (about 4 s on a 2-core machine once `tentacle warmup --slots 8 scenes/mesh-obstacles.yaml`
# has compiled its solvers, about 8 s on CasADi's virtual machine before). The optimiser
# sees each mesh as boxes round its convex pieces, eight of them round the ring's hole, and
# with the default 3 slots a backbone sample in the hole is kept clear of only the 3
# nearest: the NLPs leave it to the others and end infeasible, and no plan is found within
# the limit. The boxes also narrow the hole: the configuration above is 18.7 mm from the
# ring's mesh but overlaps its boxes by 1.1 mm, so the planner finds goals of its own.
# Time limit 20 s, not the default 10 s, for the first plan on the virtual machine.
version: 1
name: mesh-obstacles
robot:
  sections:
    - length: {min: 0.10, max: 0.30}
      diameter: 0.035
      actuation: {kind: cables, count: 4, offset: 0.013, tension: {min: 0, max: 60}}
      stiffness: {bending: 0.03, axial: 4000.0, rest_length: 0.26}
    - length: {min: 0.10, max: 0.30}
      diameter: 0.030
      actuation: {kind: cables, count: 4, offset: 0.011, angle: 45, tension: {min: 0, max: 40}}
      stiffness: {bending: 0.015, axial: 3000.0, rest_length: 0.26}
start:
  - {length: 0.25, curvature: 0, direction: 0}
  - {length: 0.25, curvature: 0, direction: 0}
obstacles:
  - {name: ring, kind: mesh, file: meshes/ring.ply, position: [0.20, 0.0, 0.27], rpy: [0, 66, 0]}
  - {name: rock, kind: mesh, file: meshes/rock.stl, scale: 0.01, position: [0.30, -0.15, 0.04], rpy: [0, 0, 30]}
  - {name: pipe, kind: mesh, file: meshes/pipe.obj, position: [0.10, 0.20, 0.05], rpy: [90, 0, 0]}
goal:
  kind: reach
  position: [0.32, 0.0, 0.30]
  tolerance: 0.005
  direction: [1, 0, 0]
  direction_tolerance: 15
planner:
  time_limit: 20
