#pragma once
/// TUM RGB-D trajectory files: one pose per line, `timestamp tx ty tz qx qy qz qw` (seconds, metres,
/// unit quaternion of T_W_S), '#' comments, blank lines ignored. The time stamp is converted to
/// nanoseconds exactly for decimal notation ("1305031102.160407"), and through long double for
/// scientific notation ("1.403715529112143517e+09", as in some evo test files).
#include <string>
#include <vector>

#include "dvslam/core/error.hpp"
#include "dvslam/datasets/types.hpp"

namespace dvslam::datasets {

/// Errors: kind "io" (unreadable), "parse" (file:line, wrong field count or a non-number), "order"
/// (a time stamp smaller than the previous one), "quaternion" (zero-norm quaternion), "empty" (no
/// pose). A row repeating the previous row's time stamp is skipped (the first one is kept): some
/// published estimator outputs (evo's V102.txt) contain such rows.
core::Result<std::vector<StampedPose>> read_tum_trajectory(const std::string& path);
/// Writes with 9 decimals for time and position; the header comment names the columns.
core::Status write_tum_trajectory(const std::string& path, const std::vector<StampedPose>& poses);

}  // namespace dvslam::datasets
