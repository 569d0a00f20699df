# A 5 cm PMB ice cube, fixed at its base, 10 steps: the smallest useful scene.
name: pmb-block
lattice: {spacing: 0.01}
materials:
  ice:
    model: pmb
    density: 900
    youngs_modulus: 120e6
bodies:
  - name: block
    material: ice
    shape: {type: box, min: [0, 0, 0], max: [0.05, 0.05, 0.05]}
boundaries:
  - name: base
    body: block
    type: fixed
    region: {type: edges, sides: [zmin], layers: 1}
time:
  steps: 10
