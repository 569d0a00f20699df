# LPS block for the cross-check against LAMMPS peri/lps (tests/verification/test_lammps_lps.py):
# clamped at x < 0.02 (2 layers), thrown with a uniform velocity so tension and shear waves
# run from the clamp; no failure. Influence delta/|xi|: LAMMPS peri/lps uses 1/|xi|, and a
# constant factor in the influence function cancels in LPS (it enters as w / m).
name: lps-lammps-block
lattice: {spacing: 0.01, horizon_factor: 3.015}
materials:
  ice:
    model: lps
    density: 900
    youngs_modulus: 1.2e8
    poisson_ratio: 0.3
    influence: inverse
bodies:
  - name: block
    material: ice
    shape: {type: box, min: [0, 0, 0], max: [0.1, 0.06, 0.06]}
    initial_velocity: [0.5, 0.2, -0.3]
boundaries:
  - name: clamp
    body: block
    type: fixed
    region: {type: edges, sides: [xmin], layers: 2}
time: {dt: 1.0e-5, steps: 200}
output: {fields: [displacement, velocity, damage]}
