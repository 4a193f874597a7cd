# One map landmark of an estimator.
uint64 id                       # landmark id (= the front-end track id that created it)
geometry_msgs/Point position    # world frame W (m)
float64[9] covariance           # row-major 3x3 (m^2)
float32[64] descriptor          # representative SURF descriptor
uint32 observations             # number of updates it took part in
bool active                     # in the filter's active window (SEIF) / recently observed
