#include "dvslam/estimation/dead_reckoning.hpp"

namespace dvslam::estimation {

UpdateReport DeadReckoning::update(const std::vector<Observation>& observations) {
  UpdateReport report;
  report.rejected = static_cast<int>(observations.size());
  report.associated_ids.assign(observations.size(), 0);
  return report;
}

}  // namespace dvslam::estimation
