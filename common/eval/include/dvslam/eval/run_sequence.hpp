#pragma once
/// The loop that drives any SlamFilter over an estimation::Sequence (the paper's simulation, MRCLAM,
/// the CSV export), recording one RunStep per time stamp with its map error (map_error.hpp).
#include "dvslam/estimation/filter.hpp"
#include "dvslam/estimation/sequence.hpp"

namespace dvslam::eval {

/// Initializes `filter` at the sequence's start and processes every event in time order: predict to
/// the event time with the current control, then update with the frame; a control becomes current at
/// its time stamp. Records one RunStep per distinct time stamp; RunStep::map_rmse is
/// map_rmse(filter, seq.landmarks) (MapPoints::kAsEstimated) every RunOptions::map_error_every frames
/// and at the last step.
estimation::RunResult run_sequence(estimation::SlamFilter& filter, const estimation::Sequence& seq,
                                   const estimation::RunOptions& options = {});

}  // namespace dvslam::eval
