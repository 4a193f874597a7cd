# A verified place recognition: the query frame re-observes a keyframe's landmarks.
std_msgs/Header header                 # stamp = the query frame's stamp
uint64 query_frame_index
uint64 keyframe_index
builtin_interfaces/Time keyframe_stamp
float64 score                          # normalized bag-of-words score of the candidate
uint32 inliers                         # geometric-verification inliers
geometry_msgs/Pose relative_pose       # T_kf_query: the query robot pose in the keyframe's robot frame
Correspondence[] correspondences
