# PMB block pulled apart by a non-uniform initial velocity field set through a velocity
# boundary on one end, so bonds break during the run: the partition-invariance scene.
name: pmb-breaking
lattice: {spacing: 0.01, horizon_factor: 3.015}
materials:
  ice:
    model: pmb
    density: 900
    youngs_modulus: 120e6
    failure: {type: critical_stretch, critical_stretch: 0.002}
bodies:
  - name: bar
    material: ice
    shape: {type: box, min: [0, 0, 0], max: [0.2, 0.08, 0.06]}
    initial_velocity: [0, 0.05, 0]
boundaries:
  - {name: held, body: bar, type: fixed, region: {type: edges, sides: [xmin], layers: 3}}
  - {name: pulled, body: bar, type: velocity, velocity: [2.0, 0.5, -0.3],
     region: {type: box, min: [0.17, 0, 0.03], max: [0.2, 0.08, 0.06]}}
time: {dt: auto, safety_factor: 0.8, steps: 300}
output: {history_every: 10, fields_every: 100, fields: [displacement, velocity, damage]}
