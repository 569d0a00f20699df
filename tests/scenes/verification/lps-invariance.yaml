# LPS block clamped at x = 0 and thrown at 6 m/s: bonds near the clamp exceed the critical
# stretch within the first steps, so the partition-invariance check covers bond breaking.
name: lps-invariance
lattice: {spacing: 0.01, horizon_factor: 3.015}
materials:
  ice:
    model: lps
    density: 900
    youngs_modulus: 1.2e8
    poisson_ratio: 0.3
    failure: {type: critical_stretch, critical_stretch: 0.004}
bodies:
  - name: block
    material: ice
    shape: {type: box, min: [0, 0, 0], max: [0.12, 0.08, 0.06]}
    initial_velocity: [6.0, 1.5, -2.0]
boundaries:
  - name: clamp
    body: block
    type: fixed
    region: {type: edges, sides: [xmin], layers: 2}
time: {steps: 80}
output: {fields: [displacement, velocity, damage]}
