# Verification scene with an analytic answer for a SPATIAL ladder: a fixed-free PMB bar in axial
# vibration. Square bar, free part x in [0, L] (L = 0.2 m, w = 0.04 m, L/w = 5), clamped by a
# fixed block x in [-0.03, 0] (thicker than the largest horizon of the ladders, so every free
# point near the clamp has its full family). The whole bar starts at v0 = 0.01 m/s along x; the
# clamp stops at t = 0. The projection q(t) = sum_i V_i u_x,i sin(pi x_i / (2 L)) over the free
# points is the fundamental mode, q = a sin(omega_1 t), omega_1 = (pi / (2 L)) sqrt(E / rho)
# (1-D bar theory; Rayleigh-Love lateral-inertia correction -5.1e-4 for this w/L). Its first zero
# crossing after the start is at t = pi / omega_1 = 2 L / c (1.10 ms).
# tools/icepd-convergence --reference analytic:bar | analytic:bar-lattice --metric bar_frequency.
# Every spacing of the ladders (0.01 / 2^k) divides 0.03, 0.2 and 0.04, so the clamp interface
# is at x = 0 and the free end at x = L exactly (cell-centred points).
name: pmb-bar
lattice: {spacing: 0.005, horizon_factor: 3}
materials:
  ice:
    model: pmb
    density: 900
    youngs_modulus: 120e6
bodies:
  - name: bar
    material: ice
    shape: {type: box, min: [-0.03, 0, 0], max: [0.2, 0.04, 0.04]}
    initial_velocity: [0.01, 0, 0]
boundaries:
  - name: clamp
    body: bar
    type: fixed
    region: {type: box, min: [-0.031, -0.001, -0.001], max: [0, 0.041, 0.041]}
time: {end_time: 1.5e-3}
output: {history_every: 1000000, fields_every: 1, fields: [displacement], progress_seconds: 1000}
