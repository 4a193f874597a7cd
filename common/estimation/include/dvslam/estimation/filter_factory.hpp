#pragma once
/// Creating filters by name ("odometry", "ekf", "svsf", "asvsf", and "eif"/"seif" once registered).
/// Tools (dvslam-sim), services and tests go through this, so adding a filter kind is one line in
/// filter_factory.cpp (builtin_filters()).
///
///   auto f = estimation::make_filter("asvsf", std::make_shared<StereoPointModel>());
///   auto node = core::ConfigNode::from_string("gamma: 0.2\npinv: covariance");
///   auto g = estimation::make_filter("svsf", model, {}, &node);   // filter-specific options
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "dvslam/core/config.hpp"
#include "dvslam/estimation/filter.hpp"

namespace dvslam::estimation {

/// Reads the common options. Keys: association_gate_probability, gate_known_ids, auto_id_base,
/// motion: {exact_arc, q_floor_xy, q_floor_theta}.
void load_filter_options(core::ConfigNode& n, FilterOptions& options);

/// Builds one filter; `options` is the filter's own YAML section (read with its Options::load; keys
/// nobody reads are reported by the caller's ConfigNode::finish()).
using FilterMaker = std::function<std::unique_ptr<SlamFilter>(std::shared_ptr<const MeasurementModel> model,
                                                              const FilterOptions& common, core::ConfigNode& options)>;

class FilterRegistry {
 public:
  /// Registers (or replaces) a kind.
  void add(const std::string& kind, const std::string& description, FilterMaker make);
  bool contains(const std::string& kind) const;
  /// Kinds in registration order.
  std::vector<std::string> kinds() const;
  std::string description(const std::string& kind) const;
  /// Throws std::invalid_argument for an unknown kind or a null model, core::ConfigError for bad options.
  std::unique_ptr<SlamFilter> create(const std::string& kind, std::shared_ptr<const MeasurementModel> model,
                                     const FilterOptions& common = {}, core::ConfigNode* options = nullptr) const;

 private:
  struct Entry {
    std::string kind, description;
    FilterMaker make;
  };
  std::vector<Entry> entries_;
};

/// Every filter kind of this build (a fresh registry; no global state).
FilterRegistry builtin_filters();

/// builtin_filters().create(...).
std::unique_ptr<SlamFilter> make_filter(const std::string& kind, std::shared_ptr<const MeasurementModel> model,
                                        const FilterOptions& common = {}, core::ConfigNode* options = nullptr);

}  // namespace dvslam::estimation
