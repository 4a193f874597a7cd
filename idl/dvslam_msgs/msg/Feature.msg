# One image feature: SURF keypoint, 64-D descriptor, and its 3D point (stereo) or pixel ray (monocular).
float32 u              # column in the rectified left image (px)
float32 v              # row (px)
float32 scale          # SURF scale s = 1.2 L / 9 (px)
float32 orientation    # dominant orientation (rad); 0 for upright U-SURF
float32 response       # Fast-Hessian determinant response
int8 laplacian         # sign of the Hessian trace: +1 or -1 (fast match rejection)
float32[64] descriptor # unit-norm SURF descriptor
bool has_point         # true: point/covariance are valid (stereo); false: only ray is (monocular)
geometry_msgs/Point point        # 3D point in the robot frame B (m)
float64[9] covariance            # row-major 3x3 covariance of point in B (m^2)
geometry_msgs/Vector3 ray        # unit bearing of the pixel in B
float32 disparity      # stereo disparity u_L - u_R (px); 0 when monocular
uint64 track_id        # stable id of the feature track (the landmark identity); 0 = untracked
uint32 track_length    # number of frames the track has been seen in
bool dynamic           # labelled as lying on a moving object
