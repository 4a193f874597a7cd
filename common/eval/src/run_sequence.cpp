#include "dvslam/eval/run_sequence.hpp"

#include <algorithm>
#include <limits>

#include "dvslam/eval/map_error.hpp"

namespace dvslam::eval {

using estimation::Control;
using estimation::ControlSample;
using estimation::RunOptions;
using estimation::RunResult;
using estimation::RunStep;
using estimation::Sequence;
using estimation::SlamFilter;
using estimation::UpdateReport;

RunResult run_sequence(SlamFilter& filter, const Sequence& seq, const RunOptions& options) {
  RunResult out;
  out.filter = filter.kind();
  filter.initialize(seq.start_pose, seq.start_covariance);
  const std::size_t nc = seq.controls.size(), nf = seq.frames.size();
  out.steps.reserve(nf + nc / 4 + 1);
  std::size_t ic = 0, jf = 0;
  // Controls before the start only set the current velocities.
  bool have_control = false;
  ControlSample current;
  while (ic < nc && seq.controls[ic].t_ns <= seq.t0_ns) {
    current = seq.controls[ic++];
    have_control = true;
  }
  while (jf < nf && seq.frames[jf].t_ns < seq.t0_ns) ++jf;
  core::TimeNs t = seq.t0_ns;
  const std::size_t total = nc + nf;
  std::size_t next_progress = total / 100 + 1;
  int frames_done = 0;
  while (ic < nc || jf < nf) {
    const core::TimeNs tn = std::min(ic < nc ? seq.controls[ic].t_ns : std::numeric_limits<core::TimeNs>::max(),
                                      jf < nf ? seq.frames[jf].t_ns : std::numeric_limits<core::TimeNs>::max());
    if (tn > seq.end_ns) break;
    RunStep step;
    step.t_ns = tn;
    const auto t_start = core::steady_now_ns();
    if (have_control && tn > t) {
      Control u;
      u.v = current.v;
      u.w = current.w;
      u.dt = core::to_seconds(tn - t);
      u.M = current.M_density / u.dt;
      filter.predict(u);
    }
    if (tn > t) t = tn;
    while (jf < nf && seq.frames[jf].t_ns == tn) {
      UpdateReport rep = filter.update(seq.frames[jf].observations);
      step.had_frame = true;
      step.updates += rep.updates;
      step.new_landmarks += rep.new_landmarks;
      step.rejected += rep.rejected;
      step.nis_sum += rep.nis_sum;
      if (options.keep_diagnostics) {
        step.psi_diagonal.insert(step.psi_diagonal.end(), rep.psi_diagonal.begin(), rep.psi_diagonal.end());
        step.posterior_errors.insert(step.posterior_errors.end(), rep.posterior_errors.begin(), rep.posterior_errors.end());
      }
      ++jf;
    }
    while (ic < nc && seq.controls[ic].t_ns == tn) {
      current = seq.controls[ic++];
      have_control = true;
    }
    step.step_ns = core::steady_now_ns() - t_start;
    step.pose = filter.pose();
    step.P = filter.pose_covariance();
    out.total_updates += step.updates;
    out.total_new_landmarks += step.new_landmarks;
    out.total_rejected += step.rejected;
    step.map_rmse = std::numeric_limits<double>::quiet_NaN();
    if (step.had_frame) {
      ++frames_done;
      if (!seq.landmarks.empty() && options.map_error_every > 0 && frames_done % options.map_error_every == 0)
        step.map_rmse = map_rmse(filter, seq.landmarks, &step.map_matched);
    }
    out.steps.push_back(std::move(step));
    if (options.progress && ic + jf >= next_progress) {
      options.progress(static_cast<double>(ic + jf) / static_cast<double>(total));
      next_progress += total / 100 + 1;
    }
  }
  if (!out.steps.empty() && !seq.landmarks.empty())
    out.steps.back().map_rmse = map_rmse(filter, seq.landmarks, &out.steps.back().map_matched);
  out.final_map = filter.landmarks();
  if (options.progress) options.progress(1.0);
  return out;
}

}  // namespace dvslam::eval
