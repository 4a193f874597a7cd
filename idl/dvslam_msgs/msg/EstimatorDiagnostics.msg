# Per-step diagnostics of one estimator instance.
std_msgs/Header header          # stamp = the processed frame's stamp
string filter                   # ekf | eif | seif | svsf | asvsf (instance name)
uint64 frame_index
float64 nis                     # mean normalized innovation squared of the step's updates
uint32 updates                  # observations used
uint32 rejected                 # observations gated out
uint32 new_landmarks
uint32 landmarks                # map size
uint32 active_landmarks         # SEIF active set size
float64 step_time_us            # filter time for this frame
float64 pose_covariance_trace   # trace of the 3x3 pose covariance (m^2 + rad^2)
float64[] psi_diagonal          # ASVSF: diag of the boundary layer matrix per update (3 per update)
float64[] posterior_errors      # SVSF/ASVSF: a posteriori errors (3 per update)
int64 capture_wall_ns           # wall clock the frame was captured (latency accounting)
int64 features_wall_ns          # when the front-end published the frame (0: unknown)
string tracking_state           # initializing | tracking | lost | relocalized
string tracking_reason          # why (e.g. "4 frames with fewer than 12 features fitting the map")
