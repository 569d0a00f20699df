# Benchmark plate: the paper's level ice (1 m x 1 m x 0.06 m, dx = 0.01 m, delta = 3.015 dx,
# 60,000 points, 96.4 bonds per point on average) with three fixed edges and the rigid pile
# (d = 50 mm, lattice points) just touching the free edge, moving at 0.5 m/s. The material and
# contact maps are replaced per case by tests/benchmarks/run-plate (--set); as written: PMB with
# critical-stretch failure, no contact. Fields and history are kept out of the timed steps.
name: plate
lattice: {spacing: 0.01, horizon_factor: 3.015}
materials:
  ice:
    model: pmb
    density: 900
    youngs_modulus: 120e6
    poisson_ratio: 0.25
    failure: {type: critical_stretch, critical_stretch: 0.002}
bodies:
  - name: ice
    material: ice
    shape: {type: box, min: [0, 0, 0], max: [1.0, 1.0, 0.06]}
  - name: pile
    rigid: true
    shape: {type: cylinder, base: [1.03, 0.5, -0.02], axis: z, radius: 0.025, length: 0.1}
    motion: {velocity: [-0.5, 0, 0]}
boundaries:
  - {name: fixed-edges, body: ice, type: fixed, region: {type: edges, sides: [xmin, ymin, ymax], layers: 3}}
contact: {enabled: false}
time: {dt: 4.66e-6, steps: 20}
output: {history_every: 100000, fields_every: 0, fields: [], progress_seconds: 1000}
