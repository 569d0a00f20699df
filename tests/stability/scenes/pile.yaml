# Stability matrix base scene: a small PMB ice plate (8 x 6 x 3 points) hit at its free edge
# x = 0 by a rigid cylindrical pile moving +x; far edge fixed. The matrix varies the pile
# speed (bodies.1.motion.velocity) from 1 mm/s to 20 m/s with --set.
name: stab-pile
lattice: {spacing: 0.01, horizon_factor: 3.0}
materials:
  ice:
    model: pmb
    density: 900
    youngs_modulus: 120e6
    failure: {type: critical_stretch, critical_stretch: 0.002}
bodies:
  - name: ice
    material: ice
    shape: {type: box, min: [0, 0, 0], max: [0.08, 0.06, 0.03]}
  - name: pile
    rigid: true
    shape: {type: cylinder, base: [-0.011, 0.03, -0.01], axis: z, radius: 0.01, length: 0.05}
    motion: {velocity: [1.0, 0, 0]}
boundaries:
  - name: far-edge
    body: ice
    type: fixed
    region: {type: edges, sides: [xmax], layers: 2}
time: {steps: 200}
output: {history_every: 10, fields_every: 0, progress_seconds: 1000}
