#pragma once
/// YAML configuration into plain *Options structs (yaml-cpp).
///
/// Usage, in an Options struct:
///   void load(core::ConfigNode& n) {        // reads keys, keeps defaults for missing ones
///     n.get("gamma", gamma, core::Range{0.0, 1.0, /*hi_open=*/true});
///     n.get("pinv", pinv, {"basic", "covariance"});
///   }
/// then `node.finish()` rejects any key nobody read. Every error is a core::ConfigError naming the
/// file, the full dotted key and the reason (unknown key, wrong type, out of range).
#include <yaml-cpp/yaml.h>

#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <type_traits>
#include <string>
#include <vector>

#include "dvslam/core/error.hpp"

namespace dvslam::core {

/// Closed interval [lo, hi] (or half-open at either end) for numeric values.
struct Range {
  double lo{-std::numeric_limits<double>::infinity()};
  double hi{std::numeric_limits<double>::infinity()};
  bool hi_open{false};
  bool lo_open{false};
};

class ConfigNode {
 public:
  /// Parse a YAML file; throws ConfigError (key "<file>") if it cannot be read or parsed.
  static ConfigNode load_file(const std::string& path);
  /// Parse YAML text; `name` is used in error messages in place of a file name.
  static ConfigNode from_string(const std::string& text, const std::string& name = "<string>");
  /// An empty mapping (all defaults).
  static ConfigNode empty(const std::string& name = "<defaults>");

  bool has(const std::string& key) const;
  /// A child mapping; if absent, an empty child (all defaults). Throws if present and not a map.
  ConfigNode child(const std::string& key);
  /// The elements of a sequence of mappings (`objects: [{...}, {...}]`), as nodes whose keys are named
  /// `key[i].sub` in errors and checked by finish(). Absent → empty; present but not a sequence of
  /// mappings → ConfigError.
  std::vector<ConfigNode> sequence(const std::string& key);
  /// The keys present at this level.
  std::vector<std::string> keys() const;

  /// Read `key` into `out` if present (wrong type → ConfigError); leave the default otherwise.
  template <class T>
  bool get(const std::string& key, T& out);
  template <class T>
  bool get(const std::string& key, T& out, const Range& range);
  /// Strings restricted to a set of choices.
  bool get(const std::string& key, std::string& out, const std::set<std::string>& choices);
  /// An enumeration by name: `names` maps each accepted string to its value (a wrong one is refused
  /// with the list, like the choices above). The options hold the enum, not the string.
  template <class E>
  bool get_enum(const std::string& key, E& out, const std::vector<std::pair<std::string, E>>& names);
  /// Like get, but a missing key is an error.
  template <class T>
  void require(const std::string& key, T& out);

  /// Mark `key` (and everything below it) as read, for values the caller parses itself from yaml().
  void consume(const std::string& key) const;

  /// Throws ConfigError for every key at this level or below that nothing read.
  void finish() const;

  /// Every key that was asked for, with its effective value (from the file or the default), as
  /// "dotted.key: value" lines in the order they were read — logged by services at start.
  std::string effective() const;

  /// A ConfigError for `key` of this node with `reason` (for validate() methods).
  [[noreturn]] void fail(const std::string& key, const std::string& reason) const;
  const std::string& file() const { return state_->file; }
  std::string path(const std::string& key) const { return prefix_.empty() ? key : prefix_ + "." + key; }
  const YAML::Node& yaml() const { return node_; }

 private:
  struct State {
    std::string file;
    std::set<std::string> used;  // full dotted paths read
    std::vector<std::pair<std::string, std::string>> effective;  // path → value, in read order
  };
  void record(const std::string& key, const std::string& value) const;
  template <class T>
  static std::string to_text(const T& v);
  ConfigNode(YAML::Node node, std::shared_ptr<State> state, std::string prefix)
      : node_(std::move(node)), state_(std::move(state)), prefix_(std::move(prefix)) {}
  void mark(const std::string& key) const { state_->used.insert(path(key)); }
  void check_unused(const YAML::Node& n, const std::string& prefix) const;
  template <class T>
  T convert(const std::string& key, const YAML::Node& v) const;

  YAML::Node node_;
  std::shared_ptr<State> state_;
  std::string prefix_;
};

/// Throws ConfigError(file, key, reason) unless `ok`.
inline void config_check(bool ok, const std::string& file, const std::string& key, const std::string& reason) {
  if (!ok) throw ConfigError(file, key, reason);
}

// ---- template implementation ----
template <class E>
bool ConfigNode::get_enum(const std::string& key, E& out, const std::vector<std::pair<std::string, E>>& names) {
  std::string name;
  std::set<std::string> choices;
  for (const auto& [n, v] : names) {
    choices.insert(n);
    if (v == out && name.empty()) name = n;
  }
  if (!get(key, name, choices)) return false;
  for (const auto& [n, v] : names)
    if (n == name) out = v;
  return true;
}

template <class T>
T ConfigNode::convert(const std::string& key, const YAML::Node& v) const {
  try {
    if constexpr (std::is_same_v<T, bool>) {
      if (!v.IsScalar()) throw YAML::Exception(YAML::Mark::null_mark(), "not a scalar");
      return v.as<bool>();
    } else if constexpr (std::is_integral_v<T>) {
      if (!v.IsScalar()) throw YAML::Exception(YAML::Mark::null_mark(), "not a scalar");
      const std::string s = v.Scalar();
      if (s.find_first_of(".eE") != std::string::npos && s.find("0x") == std::string::npos)
        throw YAML::Exception(YAML::Mark::null_mark(), "not an integer");
      return v.as<T>();
    } else if constexpr (std::is_floating_point_v<T>) {
      if (!v.IsScalar()) throw YAML::Exception(YAML::Mark::null_mark(), "not a scalar");
      return v.as<T>();
    } else if constexpr (std::is_same_v<T, std::string>) {
      if (!v.IsScalar()) throw YAML::Exception(YAML::Mark::null_mark(), "not a scalar");
      return v.as<std::string>();
    } else {
      if (!v.IsSequence()) throw YAML::Exception(YAML::Mark::null_mark(), "not a sequence");
      return v.as<T>();
    }
  } catch (const YAML::Exception&) {
    std::string want;
    if constexpr (std::is_same_v<T, bool>) want = "a boolean";
    else if constexpr (std::is_integral_v<T>) want = "an integer";
    else if constexpr (std::is_floating_point_v<T>) want = "a number";
    else if constexpr (std::is_same_v<T, std::string>) want = "a string";
    else want = "a list";
    std::string got = v.IsScalar() ? "'" + v.Scalar() + "'" : (v.IsSequence() ? "a list" : (v.IsMap() ? "a mapping" : "null"));
    fail(key, "wrong type: expected " + want + ", got " + got);
  }
}

template <class T>
std::string ConfigNode::to_text(const T& v) {
  if constexpr (std::is_same_v<T, bool>) {
    return v ? "true" : "false";
  } else if constexpr (std::is_arithmetic_v<T>) {
    std::ostringstream ss;
    ss << v;
    return ss.str();
  } else if constexpr (std::is_same_v<T, std::string>) {
    return v.empty() ? "\"\"" : v;
  } else {
    std::string s = "[";
    for (const auto& x : v) s += (s.size() > 1 ? ", " : "") + to_text(x);
    return s + "]";
  }
}

template <class T>
bool ConfigNode::get(const std::string& key, T& out) {
  if (!has(key)) {
    record(key, to_text(out) + "  (default)");
    return false;
  }
  mark(key);
  out = convert<T>(key, node_[key]);
  record(key, to_text(out));
  return true;
}

template <class T>
bool ConfigNode::get(const std::string& key, T& out, const Range& r) {
  T tmp = out;
  if (!get(key, tmp)) return false;
  const double x = static_cast<double>(tmp);
  const bool lo_ok = r.lo_open ? x > r.lo : x >= r.lo;
  const bool hi_ok = r.hi_open ? x < r.hi : x <= r.hi;
  if (!(lo_ok && hi_ok) || x != x) {
    fail(key, "value " + node_[key].Scalar() + " out of range " + (r.lo_open ? "(" : "[") + to_text(r.lo) + ", " +
                  to_text(r.hi) + (r.hi_open ? ")" : "]"));
  }
  out = tmp;
  return true;
}

template <class T>
void ConfigNode::require(const std::string& key, T& out) {
  if (!has(key)) fail(key, "missing required key");
  get(key, out);
}

}  // namespace dvslam::core
