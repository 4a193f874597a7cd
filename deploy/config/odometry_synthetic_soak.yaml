# odometry_bridge for the soak benchmark (deploy/soak.yaml): odometry_synthetic.yaml for 12 laps, like
# camera_synthetic_soak.yaml (both sources must cover the same route).
service: {name: odometry}
odometry_bridge:
  source: synthetic
  world: office_loop
  laps: 12
  seed: 7
  sigma_v: 0.01
  sigma_w: 0.005
