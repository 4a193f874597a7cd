# The features of one (stereo) frame, produced by feature_frontend.
std_msgs/Header header          # stamp = image capture time; frame_id = robot frame ("base_link")
string camera_id
uint64 frame_index              # index of the image pair at the source
uint32 image_width              # px
uint32 image_height             # px
float64 fx                      # rectified left camera intrinsics (px)
float64 fy
float64 cx
float64 cy
float64 baseline                # m; 0 for monocular
geometry_msgs/Pose camera_pose  # T_B_C: left camera in the robot frame
int64 capture_wall_ns           # wall clock when the image was captured (latency accounting)
int64 processed_wall_ns         # wall clock when the front-end finished
Feature[] features
