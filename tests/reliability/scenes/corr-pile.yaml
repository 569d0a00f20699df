# Sampling tests (tests/reliability/test_sampling.py): a small correspondence ice plate with
# equivalent-strain failure and Silling 2017 stabilisation, crushed at its free edge by a
# rigid pile through the contact pass, so bonds break while the run samples.
name: corr-pile
lattice: {spacing: 0.01, horizon_factor: 3}
materials:
  ice:
    model: correspondence
    density: 900
    youngs_modulus: 120e6
    poisson_ratio: 0.3
    failure: {type: equivalent_strain, critical_equivalent_strain: 0.0325}
    stabilization: {type: silling2017, coefficient: 0.1}
bodies:
  - name: ice
    material: ice
    shape: {type: box, min: [0, 0, 0], max: [0.12, 0.12, 0.03]}
  - name: pile
    rigid: true
    shape: {type: cylinder, base: [-0.0151, 0.06, -0.01], axis: z, radius: 0.015, length: 0.05}
    motion: {velocity: [5.0, 0, 0]}
boundaries:
  - name: fixed-edges
    body: ice
    type: fixed
    region: {type: edges, sides: [xmax, ymin, ymax], layers: 3}
contact: {stiffness_factor: 5, radius_factor: 0.5}
time: {dt: 4.66e-6, steps: 400}
output:
  history_every: 10
  fields_every: 100
  fields: [displacement, velocity, damage, von_mises_stress]
  progress_seconds: 1000
