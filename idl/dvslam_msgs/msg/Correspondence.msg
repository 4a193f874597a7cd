# A verified correspondence of a place match: a query feature is an old landmark.
uint32 feature_index            # index into the query FeatureFrame's features
uint64 track_id                 # the query feature's (new) track id
uint64 landmark_id              # the old landmark it re-observes
geometry_msgs/Point query_point # the query feature's 3D point in the robot frame (m)
geometry_msgs/Point old_point   # the old landmark's point in the matched keyframe's robot frame (m)
