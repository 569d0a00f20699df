# expect: key 'contact.radius_factor': expected a positive number <= 1.5 (half of lattice.horizon_factor = 3
name: corpus
lattice: {spacing: 0.01, horizon_factor: 3}
materials:
  ice: {model: pmb, density: 900, youngs_modulus: 1.0e8}
bodies:
  - name: ice
    material: ice
    shape: {type: box, min: [0, 0, 0], max: [0.1, 0.1, 0.05]}
  - name: pile
    rigid: true
    shape: {type: cylinder, base: [0.2, 0.05, 0], axis: z, radius: 0.02, length: 0.1}
contact: {stiffness_factor: 5, radius_factor: 1.0e6}
time: {steps: 10}
