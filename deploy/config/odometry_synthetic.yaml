# odometry_bridge on the synthetic world's wheel odometry (its noise model: sigma_v 0.01 m/s, sigma_w 0.005 rad/s).
service: {name: odometry}
odometry_bridge:
  source: synthetic
  world: office_loop
  seed: 7
  sigma_v: 0.01
  sigma_w: 0.005
