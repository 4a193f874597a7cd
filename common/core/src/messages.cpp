#include "dvslam/core/messages.hpp"

namespace dvslam::core {

Eigen::Matrix3d PoseWithCovarianceStamped::covariance2() const {
  const int idx[3] = {0, 1, 5};
  Eigen::Matrix3d P;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) P(i, j) = covariance(idx[i], idx[j]);
  return P;
}

PoseWithCovarianceStamped PoseWithCovarianceStamped::from_pose2(const Header& h, const Pose2& r, const Eigen::Matrix3d& P_rr) {
  PoseWithCovarianceStamped out;
  out.header = h;
  out.position = Eigen::Vector3d(r.x, r.y, 0.0);
  out.orientation = yaw_quaternion(r.theta);
  const int idx[3] = {0, 1, 5};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) out.covariance(idx[i], idx[j]) = P_rr(i, j);
  return out;
}

}  // namespace dvslam::core
