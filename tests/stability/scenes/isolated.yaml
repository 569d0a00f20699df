# Stability matrix base scene: a single ice point with no bonds (a 1 dx cube) far from a small
# block. Its force is always zero; dt comes from the block. Without the block (matrix case
# "only unbonded points") no term sets a limit and an automatic dt is refused.
name: stab-isolated
lattice: {spacing: 0.01, horizon_factor: 3.0}
materials:
  ice:
    model: pmb
    density: 900
    youngs_modulus: 120e6
bodies:
  - name: block
    material: ice
    shape: {type: box, min: [0, 0, 0], max: [0.05, 0.05, 0.05]}
    initial_velocity: [0, 0, 0.1]
  - name: dust
    material: ice
    shape: {type: box, min: [0.2, 0, 0], max: [0.21, 0.01, 0.01]}
    initial_velocity: [0.5, 0, 0]
time: {steps: 200}
output: {history_every: 10, fields_every: 0, progress_seconds: 1000}
