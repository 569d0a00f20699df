# Uses every key of the scene format (docs/scene-format.md).
name: ice-cylinder-full
description: "Ice plate pushed against a rigid cylindrical pile"
domain: {min: [-0.1, -0.1, -0.1], max: [1.1, 0.6, 0.2]}
lattice: {spacing: 0.01, horizon_factor: 3.015}
partition: cells
materials:
  ice:
    model: correspondence
    density: 900
    youngs_modulus: 120e6
    poisson_ratio: 0.3
    influence: gaussian
    stress: svk
    failure: {type: equivalent_strain, critical_equivalent_strain: 0.001}
    stabilization: {type: silling2017, coefficient: 0.1}
  soft-ice:
    model: lps
    density: 880
    youngs_modulus: 5.0e7
    poisson_ratio: 0.25
    influence: inverse
    failure: {type: critical_stretch, critical_stretch: 0.002}
bodies:
  - name: ice
    material: ice
    shape: {type: box, min: [0, 0, 0], max: [1.0, 0.5, 0.05]}
    initial_velocity: [-0.1, 0, 0]
  - name: floe
    material: soft-ice
    shape: {type: cylinder, base: [0.5, 0.25, 0.06], axis: z, radius: 0.1, length: 0.04}
  - name: pile
    rigid: true
    representation: analytic
    shape: {type: cylinder, base: [1.05, 0.25, -0.05], axis: z, radius: 0.04, length: 0.2}
    motion: {velocity: [-0.5, 0, 0], ramp_time: 0.01}
boundaries:
  - name: fixed-edges
    body: ice
    type: fixed
    region: {type: edges, sides: [xmin, ymin, ymax], layers: 3}
  - name: push
    body: floe
    type: velocity
    velocity: [0.2, 0, 0]
    region: {type: box, min: [0.4, 0.15, 0.06], max: [0.45, 0.35, 0.1]}
  - name: everything
    body: floe
    type: fixed
    region: {type: all}
contact: {enabled: true, stiffness_factor: 4, radius_factor: 0.6}
time:
  dt: 1.0e-7
  safety_factor: 0.5
  end_time: 0.02
  steps: 5000
  integrator: velocity_verlet
  allow_unstable_dt: true
output:
  history_every: 10
  fields_every: 100
  fields: [displacement, velocity, damage, von_mises_stress, body]
  progress_seconds: 2.5
