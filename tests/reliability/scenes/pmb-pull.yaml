# A PMB bar pulled apart: one end fixed, the other moved at 2 m/s, so bonds near the pulled end
# break within a few hundred steps. Used by the restart tests (tests/reliability).
name: pmb-pull
lattice: {spacing: 0.005}
materials:
  ice:
    model: pmb
    density: 900
    youngs_modulus: 120e6
    failure: {type: critical_stretch, critical_stretch: 0.001}
bodies:
  - name: bar
    material: ice
    shape: {type: box, min: [0, 0, 0], max: [0.06, 0.025, 0.025]}
boundaries:
  - name: anchor
    body: bar
    type: fixed
    region: {type: edges, sides: [xmin], layers: 2}
  - name: pull
    body: bar
    type: velocity
    velocity: [2.0, 0, 0]
    region: {type: edges, sides: [xmax], layers: 2}
time: {steps: 300}
output: {history_every: 1, fields_every: 50, progress_seconds: 60}
checkpoint: {every_steps: 50, keep: 2}
