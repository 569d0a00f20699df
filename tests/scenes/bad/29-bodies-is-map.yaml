# expect: :6: key 'bodies': expected a non-empty list of bodies, found a map
name: corpus
lattice: {spacing: 0.01, horizon_factor: 3}
materials:
  ice: {model: pmb, density: 900, youngs_modulus: 1.0e8}
bodies: {ice: 1}
time: {steps: 10}
