# expect: :2: expected a map of scene keys
- name: corpus
- lattice: 1
