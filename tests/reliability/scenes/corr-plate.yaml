# A correspondence plate with more points than an HDF5 attribute can hold one double for
# (64 KiB / 8 B = 8,192): 60 x 60 x 3 = 10,800 points. The correspondence term checkpoints one
# retention factor per point, so this is the size at which that state stopped fitting in an
# attribute (the paper plate has 60,000). Used by tests/reliability/test_restart.py.
name: corr-plate
lattice: {spacing: 0.005}
materials:
  ice:
    model: correspondence
    density: 900
    youngs_modulus: 120e6
    poisson_ratio: 0.3
    failure: {type: equivalent_strain, critical_equivalent_strain: 0.0325}
    stabilization: {type: silling2017, coefficient: 0.1}
bodies:
  - name: plate
    material: ice
    shape: {type: box, min: [0, 0, 0], max: [0.3, 0.3, 0.015]}
boundaries:
  - name: anchor
    body: plate
    type: fixed
    region: {type: edges, sides: [xmin], layers: 2}
  - name: pull
    body: plate
    type: velocity
    velocity: [2.0, 0, 0]
    region: {type: edges, sides: [xmax], layers: 2}
time: {steps: 6}
output: {history_every: 1, fields_every: 3, progress_seconds: 60}
checkpoint: {every_steps: 2, keep: 3}
