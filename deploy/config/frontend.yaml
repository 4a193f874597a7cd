# feature_frontend: calibration from the camera_info topics; the left camera's pose on the robot from
# the world's rig (on a real robot give T_B_L: [12 numbers] instead).
service: {name: frontend}
feature_frontend:
  calibration: camera_info
  T_B_L_world: office_loop
  queue_depth: 2
