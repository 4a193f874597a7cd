#pragma once
/// Plain-CSV export / import of a landmark-SLAM input sequence with 3D point observations in the robot
/// frame (the paper's scenario), so that other tools (e.g. a peer implementation) run on identical
/// input. A folder holds:
///   controls.csv      t_ns,v,w              measured velocities (m/s, rad/s), held until the next row
///   observations.csv  t_ns,landmark_id,x,y,z  3D points in the robot frame B (m); rows of one t_ns = one frame
///   groundtruth.csv   t_ns,x,y,theta        true pose in W (m, m, rad); the first row is the start
///   landmarks.csv     id,x,y,z              true landmark positions in W (m)
///   noise.yaml        the σ the filters assume (sigma_v, sigma_w per control sample of
///                     control_period_s; sigma_z per robot-frame axis), scenario name, seed
/// Numbers are written with 17 significant digits, so an imported sequence equals the exported one.
#include <cstdint>
#include <string>

#include "dvslam/core/error.hpp"
#include "dvslam/estimation/sequence.hpp"
#include "dvslam/sim/paper_scenario.hpp"

namespace dvslam::sim {

struct ExportedScenario {
  estimation::Sequence sequence;
  PaperNoise noise;
  double control_period_s{0.1};
  std::string scenario;  ///< e.g. "paper"
  std::uint64_t seed{0};
};

/// Writes the folder (created if needed).
core::Status export_scenario(const std::string& dir, const ExportedScenario& s);
/// Reads a folder written by export_scenario (or by hand in the same format). Every malformed line is
/// an error naming the file and line.
core::Result<ExportedScenario> import_scenario(const std::string& dir);

}  // namespace dvslam::sim
