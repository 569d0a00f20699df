# Verification scene with an analytic answer: two PMB points one dx apart, the first fixed, the
# second starting at v0 = 0.01 m/s along the bond. The bond force is exactly linear for motion
# along it, f = c (u/dx) V, so u(t) = (v0/omega) sin(omega t), omega^2 = c V / (rho dx),
# c = 18 k / (pi delta^4). tools/icepd-convergence --reference analytic:oscillator.
name: oscillator
lattice: {spacing: 0.01, horizon_factor: 1.5}
materials:
  ice:
    model: pmb
    density: 900
    youngs_modulus: 120e6
bodies:
  - name: pair
    material: ice
    shape: {type: box, min: [0, 0, 0], max: [0.02, 0.01, 0.01]}
    initial_velocity: [0.01, 0, 0]
boundaries:
  - name: anchor
    body: pair
    type: fixed
    region: {type: box, min: [0, 0, 0], max: [0.01, 0.01, 0.01]}
time: {end_time: 6.0e-4}
output: {history_every: 1000000, fields_every: 0, fields: [displacement, velocity], progress_seconds: 1000}
