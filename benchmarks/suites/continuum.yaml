# The continuum-robot planning suite (tentacle bench): six scene families, 520 problems.
#
# Each family is a base scene from scenes/ plus seeded variations; problem i of a family
# is reproducible from this file alone (`tentacle bench benchmarks/suites/continuum.yaml
# -o OUT --generate-only` writes every problem as a scene file). Amounts are in metres
# (converted to a base scene's unit), fractions and degrees. Structural variants
# (section-length scales, clutter counts, mesh layouts) are few and discrete because each
# one builds its own trajectory NLP.
version: 1
name: continuum-v1
seed: 2026
time_limit: 5
families:
  - name: gap-reach
    description: two-section cable arm reaching through a slot between two walls
    base: ../../scenes/reach-through-gap.yaml
    count: 80
    length_scales: [1.0, 0.96]
    obstacles: {position: 0.008, size: 0.1}
    goal: {position: 0.015}
  - name: cluttered-reach
    description: three-section cable arm among 12, 20 or 28 primitives
    base: ../../scenes/cluttered-reach.yaml
    count: 120
    obstacles: {position: 0.01, size: 0.1, yaw: 10}
    goal: {position: 0.03}
    fixed: [table]
    clutter:
      counts: [0, 8, 16]
      kind: sphere
      size: [0.012, 0.03]
      region: {min: [-0.45, -0.45, 0.05], max: [0.55, 0.55, 0.85]}
      keep_out: {axis: 0.07, goal: 0.06}
  - name: mesh-clutter
    description: two-section four-cable arm threading a mesh ring among mesh rocks and a pipe
    base: ../../scenes/mesh-obstacles.yaml
    count: 60
    mesh_layouts: 2
    obstacles: {position: 0.01, yaw: 5}
    goal: {position: 0.01}
    clutter:
      counts: [3]
      kind: mesh
      file: ../../scenes/meshes/rock.stl
      size: [0.5, 0.9]
      region: {min: [-0.4, -0.4, 0.0], max: [0.5, 0.4, 0.5]}
      keep_out: {axis: 0.1, goal: 0.08}
  - name: wrap-pole
    description: three-section arm wrapping two sections 300 deg around a pole of varied radius
    base: ../../scenes/wrap-pole.yaml
    count: 80
    obstacles: {position: 0.008, size: 0.12}
    fixed_pose: [pole]
  - name: air-octor
    description: Air-Octor-like two-section cable-and-chamber trunk (cm units), past a block under a ball
    base: ../../scenes/air-octor.yaml
    count: 80
    length_scales: [1.0, 0.94]
    obstacles: {position: 0.01, size: 0.1}
    goal: {position: 0.015}
  - name: octarm
    description: OctArm-like three-section pneumatic arm reaching over a wall under gravity
    base: ../../scenes/octarm.yaml
    count: 100
    length_scales: [1.0, 0.96]
    obstacles: {position: 0.02, size: 0.1, yaw: 10}
    goal: {position: 0.04}
    fixed: [ground, vehicle]
