#include "dvslam/estimation/filter_factory.hpp"

#include <stdexcept>

#include "dvslam/estimation/asvsf.hpp"
#include "dvslam/estimation/dead_reckoning.hpp"
#include "dvslam/estimation/ekf.hpp"
#include "dvslam/estimation/eif.hpp"
#include "dvslam/estimation/seif.hpp"
#include "dvslam/estimation/svsf.hpp"

namespace dvslam::estimation {

void load_filter_options(core::ConfigNode& n, FilterOptions& o) { core::load_options(n, o); }

void FilterRegistry::add(const std::string& kind, const std::string& description, FilterMaker make) {
  for (auto& e : entries_) {
    if (e.kind == kind) {
      e.description = description;
      e.make = std::move(make);
      return;
    }
  }
  entries_.push_back({kind, description, std::move(make)});
}

bool FilterRegistry::contains(const std::string& kind) const {
  for (const auto& e : entries_)
    if (e.kind == kind) return true;
  return false;
}

std::vector<std::string> FilterRegistry::kinds() const {
  std::vector<std::string> out;
  for (const auto& e : entries_) out.push_back(e.kind);
  return out;
}

std::string FilterRegistry::description(const std::string& kind) const {
  for (const auto& e : entries_)
    if (e.kind == kind) return e.description;
  return {};
}

std::unique_ptr<SlamFilter> FilterRegistry::create(const std::string& kind, std::shared_ptr<const MeasurementModel> model,
                                                   const FilterOptions& common, core::ConfigNode* options) const {
  if (!model) throw std::invalid_argument("make_filter: no measurement model");
  for (const auto& e : entries_) {
    if (e.kind != kind) continue;
    if (options) return e.make(std::move(model), common, *options);
    core::ConfigNode empty = core::ConfigNode::empty("<" + kind + " defaults>");
    return e.make(std::move(model), common, empty);
  }
  std::string known;
  for (const auto& e : entries_) known += (known.empty() ? "" : ", ") + e.kind;
  throw std::invalid_argument("unknown filter kind '" + kind + "' (known: " + known + ")");
}

FilterRegistry builtin_filters() {
  FilterRegistry r;
  // One line per filter kind. EIF / SEIF (issue 4) register here too.
  r.add("odometry", "dead reckoning: the motion model only (§2)",
        [](std::shared_ptr<const MeasurementModel> m, const FilterOptions& c, core::ConfigNode&) {
          return std::make_unique<DeadReckoning>(std::move(m), c);
        });
  r.add("ekf", "EKF-SLAM (§5.1)", [](std::shared_ptr<const MeasurementModel> m, const FilterOptions& c, core::ConfigNode& n) {
    EkfOptions o;
    o.load(n);
    return std::make_unique<EkfSlam>(std::move(m), c, o);
  });
  r.add("svsf", "SVSF-SLAM, fixed boundary layer (§5.2)",
        [](std::shared_ptr<const MeasurementModel> m, const FilterOptions& c, core::ConfigNode& n) {
          SvsfOptions o;
          o.load(n);
          return std::make_unique<SvsfSlam>(std::move(m), c, o);
        });
  r.add("asvsf", "ASVSF-SLAM, adaptive boundary layer (§5.3)",
        [](std::shared_ptr<const MeasurementModel> m, const FilterOptions& c, core::ConfigNode& n) {
          AsvsfOptions o;
          o.load(n);
          return std::make_unique<AsvsfSlam>(std::move(m), c, o);
        });
  r.add("eif", "EIF, exact information filter: dense reference (§5.4)",
        [](std::shared_ptr<const MeasurementModel> m, const FilterOptions& c, core::ConfigNode& n) {
          EifOptions o;
          o.load(n);
          return std::make_unique<Eif>(std::move(m), c, o);
        });
  r.add("seif", "SEIF, sparse extended information filter, constant time (§5.4)",
        [](std::shared_ptr<const MeasurementModel> m, const FilterOptions& c, core::ConfigNode& n) {
          SeifOptions o;
          o.load(n);
          return std::make_unique<Seif>(std::move(m), c, o);
        });
  return r;
}

std::unique_ptr<SlamFilter> make_filter(const std::string& kind, std::shared_ptr<const MeasurementModel> model,
                                        const FilterOptions& common, core::ConfigNode* options) {
  return builtin_filters().create(kind, std::move(model), common, options);
}

}  // namespace dvslam::estimation
