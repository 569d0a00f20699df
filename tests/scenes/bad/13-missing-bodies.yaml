# expect: key 'bodies': missing required key
name: corpus
lattice: {spacing: 0.01, horizon_factor: 3}
materials:
  ice: {model: pmb, density: 900, youngs_modulus: 1.0e8}
time: {steps: 10}
