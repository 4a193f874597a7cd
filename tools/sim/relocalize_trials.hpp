#pragma once
// dvslam-sim --world W --relocalize-trials N --out DIR (issue 20): map, save the map, come back,
// relocalize.
//
//   session 1  the first filter of --filter maps the world's first two laps (the offline pipeline: the
//              renderer, the front-end, SlamPipeline); its map (filter + archive, with descriptors) is
//              written to DIR/map.dvslam (checkpoint/map_file.hpp) and read back from the file.
//   session 2  the next two laps (the same route later: the moving objects elsewhere, other pixel
//              noise), their feature frames from a fresh front-end and the wheel odometry dead-reckoned.
//   trials     N starts spread evenly over session 2's first lap with no initial pose: a
//              localization::Localizer on the frames from there; time to relocalize (data time from the
//              first frame to the frame that relocalized) and the position error there. Failed: nothing
//              within 5 s.
//   localize   one Localizer over both laps from their first frame: RMSE against the truth, the frames
//              reported lost (none should be: two normal laps), CPU per frame against the mapping
//              filter's.
//   kidnap     the laps with a jump: frames [0, K) then [K + J, end) (K, J a third of the frames) while
//              the wheels report an ordinary step — the time until `lost`, until `relocalized`, and the
//              error there.
//
// Writes DIR/metrics.json {"relocalization": {"trials", "succeeded", "median_time_s", "max_error_m",
// "localize_rmse_m", ...}, "mapping": {...}}, DIR/relocalization.csv (one row per trial) and
// DIR/localize.csv (the lap: t, truth, estimate, σ, state).
#include "dvslam/offline/offline_run.hpp"
#include "sim_app.hpp"

namespace dvslam::tools {

int run_relocalize_trials(const SimAppOptions& opt, const offline::OfflineOptions& world);

}  // namespace dvslam::tools
