# An estimator's map.
std_msgs/Header header          # frame_id = "map"
string filter                   # ekf | eif | seif | svsf | asvsf (instance name)
Landmark[] landmarks
