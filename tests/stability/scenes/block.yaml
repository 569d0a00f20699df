# Stability matrix base scene: a small PMB block moving up at 0.1 m/s, held at its base, so
# every mode (including the highest-frequency one an unstable dt would amplify) is excited.
# tools/icepd-stability-matrix varies material, lattice, time and boundary keys with --set.
name: stab-block
lattice: {spacing: 0.01, horizon_factor: 3.0}
materials:
  ice:
    model: pmb
    density: 900
    youngs_modulus: 120e6
bodies:
  - name: block
    material: ice
    shape: {type: box, min: [0, 0, 0], max: [0.06, 0.06, 0.06]}
    initial_velocity: [0, 0, 0.1]
boundaries:
  - name: base
    body: block
    type: fixed
    region: {type: edges, sides: [zmin], layers: 1}
time: {steps: 200}
output: {history_every: 10, fields_every: 0, progress_seconds: 1000}
