# camera_capture on a KITTI folder (odometry or raw layout; DVSLAM_SEQUENCE_DIR overrides `path`), at the
# sequence's own time stamps. The mounting is estimated from the road plane of the first pair and
# published on rt/dvslam/camera/extrinsics; the ground truth (when the folder has poses) is the robot
# frame in W = the robot frame of the first frame.
service: {name: camera}
camera_capture:
  source: kitti
  path: ../../../shared/data/kitti_raw_0005_stereo
  extrinsics: ground
  rate: 1.0
  pace: realtime
