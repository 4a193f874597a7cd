#pragma once
/// MRCLAM robot data → an estimation::Sequence for planar range-bearing SLAM (ALGORITHMS.md §3.3):
/// full SLAM with unknown landmark positions and known ids (the subject ids), started at the Vicon
/// pose at the first odometry sample (the usual MRCLAM convention). Ground truth and the surveyed
/// landmark positions are attached for evaluation only.
#include "dvslam/core/config.hpp"
#include "dvslam/datasets/mrclam.hpp"
#include "dvslam/estimation/sequence.hpp"

namespace dvslam::datasets {

/// The noise the filters assume on MRCLAM (nothing here is fitted per robot).
struct MrclamSequenceOptions {
  /// Velocity noise as the std of the velocity error averaged over one second (m/s, rad/s), i.e. the
  /// spectral density M_density = diag(σ_v², σ_ω²)·1 s, plus terms proportional to the speeds:
  /// σ_v² = sigma_v² + (sigma_v_per_v·v)², σ_ω² = sigma_w² + (sigma_w_per_w·ω)² + (sigma_w_per_v·v)².
  double sigma_v{0.02};
  double sigma_w{0.05};
  double sigma_v_per_v{0.1};
  double sigma_w_per_w{0.1};
  double sigma_w_per_v{0.1};  ///< rad/m: heading noise while driving
  double sigma_range{0.1};    ///< m
  double sigma_bearing{0.05}; ///< rad
  double start_sigma_xy{0.01};     ///< m
  double start_sigma_theta{0.01};  ///< rad

  /// Keys: the member names.
  void load(core::ConfigNode& n);
  void validate() const;
};

/// The sequence of one robot: controls at the odometry rate, one frame per measurement time stamp
/// (z = (range, bearing), landmark_id = subject), ground truth, surveyed landmarks (z = 0).
core::Result<estimation::Sequence> mrclam_sequence(const MrclamDataset& dataset, const MrclamRobotData& robot,
                                                   const MrclamSequenceOptions& options = {});

}  // namespace dvslam::datasets
