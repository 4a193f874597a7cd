filter: asvsf
filter_common:
  association_gate_probability: 0.99
  motion: {exact_arc: true}
filter_options: {}
ekf: {}
svsf: {}
asvsf: {}
pipeline:
  max_observations: 40
  min_track_length: 3
