#pragma once
/// MRCLAM robot data → an estimation::Sequence for planar range-bearing SLAM (ALGORITHMS.md §3.3):
/// full SLAM with unknown landmark positions and known ids (the subject ids), started at the Vicon
/// pose at the first odometry sample (the usual MRCLAM convention). Ground truth and the surveyed
/// landmark positions are attached for evaluation only.
#include <limits>

#include "dvslam/core/config.hpp"
#include "dvslam/datasets/mrclam.hpp"
#include "dvslam/estimation/sequence.hpp"

namespace dvslam::datasets {

/// The noise the filters assume on MRCLAM (nothing here is fitted per robot).
struct MrclamSequenceOptions {
  /// Velocity noise as the std of the velocity error averaged over one second (m/s, rad/s), i.e. the
  /// spectral density M_density = diag(σ_v², σ_ω²)·1 s, plus terms proportional to the speeds:
  /// σ_v² = sigma_v² + (sigma_v_per_v·v)², σ_ω² = sigma_w² + (sigma_w_per_w·ω)² + (sigma_w_per_v·v)².
  /// The proportional terms come from the odometry-vs-Vicon statistics of dataset 6 over 1 s windows
  /// (all robots pooled, not fitted per robot): heading error ≈ 0.035 rad per second while moving at
  /// ≈ 0.07 m/s, distance error ≈ 0.011 m per second. Those windows miss the slowly varying part of
  /// the odometry error (wheel-diameter and heading biases), so with sigma_v = sigma_w = 0.02 dead
  /// reckoning over a whole run was overconfident (pose ANEES against Vicon 10.1 / 12.7 / 31.5 / 5.1 /
  /// 4.3 on robots 1-5, 3 expected) and so was the EKF (robot 4: 8.9). The floors below (0.04 m/s,
  /// 0.05 rad/s; one pair for all robots) bring dead reckoning to 3.2 / 4.3 / 10.3 / 1.5 / 1.3 and the
  /// EKF to 2.2 / 2.4 / 1.5 / 3.0 / 2.1 (issue 18; position RMSE 0.30 / 0.37 / 0.21 / 0.45 / 0.44 m).
  double sigma_v{0.04};
  double sigma_w{0.05};
  double sigma_v_per_v{0.1};
  double sigma_w_per_w{0.1};
  double sigma_w_per_v{0.3};  ///< rad/m: heading noise while driving
  /// Range noise grows with the range: σ_r = sigma_range + sigma_range_per_m · r (the MRCLAM sensor's
  /// errors grow from ≈ 0.06 m at 1 m to ≈ 0.25 m at 6 m, with long-range readings often short).
  double sigma_range{0.05};        ///< m
  double sigma_range_per_m{0.1};   ///< m per m of range
  double sigma_bearing{0.02}; ///< rad
  /// New landmarks are initialized only from readings up to this range (m): the sensor's long-range
  /// readings are often several decimetres short, and a landmark placed from one of them misleads the
  /// filter for a long time (used to build the RangeBearingModel; longer readings still update).
  double max_init_range{std::numeric_limits<double>::infinity()};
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
