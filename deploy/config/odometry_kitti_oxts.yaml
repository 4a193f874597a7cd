# odometry_bridge on a KITTI raw drive's OXTS (DVSLAM_SEQUENCE_DIR overrides `file`): the GPS/INS forward
# speed vf and yaw rate wu as wheel odometry, with a car's odometry errors added (2 % scale, 0.3 deg/s
# yaw-rate bias, white noise; datasets/kitti_raw.hpp). The published covariance assumes white noise of
# sigma_v / sigma_w: the scale error at ~4 m/s plus the white noise, and the bias plus the white noise.
service: {name: odometry}
odometry_bridge:
  source: kitti_oxts
  file: ../../../shared/data/kitti_raw_0005_stereo
  oxts: {scale_v: 0.02, bias_w: 0.005, sigma_v: 0.05, sigma_w: 0.005, seed: 1}
  sigma_v: 0.09
  sigma_w: 0.0071
