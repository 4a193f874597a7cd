#pragma once
/// Helpers shared by the fuzz targets (tests/fuzz): contract checks and a private scratch directory.
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "dvslam/core/error.hpp"
#include "targets.hpp"

namespace dvslam::fuzz::detail {

using Seeds = std::vector<std::pair<std::string, std::string>>;

inline void check(bool ok, const std::string& what) {
  if (!ok) fail(what);
}
/// A clean error: a kind tag and an explanation.
inline void check_error(const core::Error& e, const std::string& who) {
  check(!e.kind.empty() && !e.detail.empty(), who + ": error without kind or detail ('" + e.kind + "', '" + e.detail + "')");
}
template <class Derived>
void check_finite(const Eigen::DenseBase<Derived>& m, const std::string& what) {
  check(m.allFinite(), what + ": non-finite value in an accepted result");
}
void check_finite(double x, const std::string& what);
std::string bytes_of(const std::uint8_t* data, std::size_t size);
/// A private scratch directory (tmpfs when available) for decoders that read files.
const std::string& scratch();
/// Writes `bytes` to scratch()/name and returns the path.
std::string write_temp(const std::string& name, const std::string& bytes);
/// Counts inputs a decoder accepted (the mutation test reports the fraction, and checks every seed is).
std::uint64_t& accepted();
inline void note_accepted() { ++accepted(); }
/// Prepends the selector byte.
inline void add_seed(Seeds& out, const std::string& name, std::uint8_t selector, const std::string& body) {
  out.emplace_back(name, std::string(1, static_cast<char>(selector)) + body);
}

Seeds seeds_wire();
Seeds seeds_config();
Seeds seeds_files(const std::string& target);  // persist_file, checkpoint, place
Seeds seeds_datasets();
Seeds seeds_place_store();

}  // namespace dvslam::fuzz::detail
