#pragma once
/// The one config idiom: an options struct declares each field once — its YAML key, and its range or
/// its names — in a `fields(v)` template, and both ways of getting options go through that list:
///
///   struct AsvsfOptions {
///     double gamma{0.1};
///     PseudoInverse pinv{PseudoInverse::kCovariance};
///     template <class V> void fields(V& v) {
///       v("gamma", gamma, core::Range{0.0, 1.0, /*hi_open=*/true});
///       v("pinv", pinv, kPseudoInverseNames);                 // an enum by name
///       v.require(psi_max >= psi_min, "psi_max", "must be >= psi_min");   // a relation between fields
///     }
///     void load(core::ConfigNode& n) { core::load_options(n, *this); }
///     void validate() const { core::check_options(*this, "asvsf"); }
///   };
///
/// - load_options reads from YAML: every key through ConfigNode::get (wrong type, out of range, unknown
///   name → ConfigError naming the file and the dotted key), then the relations (ConfigNode::fail).
/// - check_options checks options built in code (constructors call it): the same ranges, names and
///   relations, ConfigError naming `where` and the key.
/// So a range is written once, validation has one form, and a file-loaded struct is checked once by
/// each path it takes (the loader while reading, the constructor for what it is given).
#include <cmath>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "dvslam/core/config.hpp"
#include "dvslam/core/error.hpp"
#include "dvslam/core/time.hpp"

namespace dvslam::core {

/// An enum's accepted names, in the order listed in error messages.
template <class E>
using EnumNames = std::vector<std::pair<std::string, E>>;

/// The name of `value` in `names` ("?" if absent: a value outside the list).
template <class E>
std::string enum_name(const EnumNames<E>& names, E value) {
  for (const auto& [n, v] : names)
    if (v == value) return n;
  return "?";
}

/// `x` inside `r` (NaN never is).
inline bool in_range(double x, const Range& r) {
  const bool lo_ok = r.lo_open ? x > r.lo : x >= r.lo;
  const bool hi_ok = r.hi_open ? x < r.hi : x <= r.hi;
  return lo_ok && hi_ok;
}

/// "[lo, hi)" and the like.
std::string range_text(const Range& r);

/// Reads an options struct's fields from a ConfigNode (load_options).
class OptionsLoader {
 public:
  explicit OptionsLoader(ConfigNode& n) : n_(n) {}
  template <class T>
  void operator()(const char* key, T& v) { n_.get(key, v); }
  template <class T>
  void operator()(const char* key, T& v, const Range& r) { n_.get(key, v, r); }
  template <class E>
  void operator()(const char* key, E& v, const EnumNames<E>& names) { n_.get_enum(key, v, names); }
  /// A duration kept in ns and read in seconds (`key` ends in _s), rounded to the ns (truncating made
  /// 0.3 s 299999999 ns, so a config that only named other keys still changed the value by 1 ns).
  void seconds(const char* key, TimeNs& ns, const Range& r_s) {
    double s = static_cast<double>(ns) * 1e-9;
    n_.get(key, s, r_s);
    ns = from_seconds(s);
  }
  /// A nested options struct under `key` (its own fields()).
  template <class O>
  void child(const char* key, O& o) {
    ConfigNode c = n_.child(key);  // absent: an empty child, so the defaults are logged under key.*
    OptionsLoader l(c);
    o.fields(l);
  }
  /// A relation between fields that ranges cannot say.
  void require(bool ok, const char* key, const std::string& reason) const {
    if (!ok) n_.fail(key, reason);
  }

 private:
  ConfigNode& n_;
};

/// Checks an options struct's fields as built in code (check_options).
class OptionsChecker {
 public:
  explicit OptionsChecker(std::string where) : where_(std::move(where)) {}
  template <class T>
  void operator()(const char* /*key*/, const T& /*v*/) {}
  template <class T>
  void operator()(const char* key, const T& v, const Range& r) {
    const double x = static_cast<double>(v);
    if (!in_range(x, r)) fail(key, "value " + std::to_string(x) + " out of range " + range_text(r));
  }
  template <class E>
  void operator()(const char* key, const E& v, const EnumNames<E>& names) {
    if (enum_name(names, v) == "?") fail(key, "value " + std::to_string(static_cast<long long>(v)) + " is not one of its names");
  }
  void seconds(const char* key, const TimeNs& ns, const Range& r_s) { (*this)(key, static_cast<double>(ns) * 1e-9, r_s); }
  template <class O>
  void child(const char* key, O& o) {
    OptionsChecker c(where_ + "." + key);
    o.fields(c);
  }
  void require(bool ok, const char* key, const std::string& reason) const {
    if (!ok) fail(key, reason);
  }

 private:
  [[noreturn]] void fail(const std::string& key, const std::string& reason) const { throw ConfigError(where_, key, reason); }
  std::string where_;
};

/// Reads every field `o.fields()` lists from `n` (missing keys keep their values), then its relations.
template <class O>
void load_options(ConfigNode& n, O& o) {
  OptionsLoader l(n);
  o.fields(l);
}

/// Runs `o.validate()` (relations between fields, for options that keep a validate() of their own) on
/// options just read from `n`, so that its errors name the file and the dotted key like the loader's.
template <class O>
void validate_loaded(const ConfigNode& n, const O& o) {
  try {
    o.validate();
  } catch (const ConfigError& e) {
    n.fail(e.key(), e.reason());
  }
}

/// Throws ConfigError("<where>", key, reason) unless every field of `o` is in its range, every enum is
/// one of its names and every relation holds. (fields() is not const, as it also serves the loader; the
/// checker only reads.)
template <class O>
void check_options(const O& o, const std::string& where) {
  OptionsChecker c(where);
  const_cast<O&>(o).fields(c);
}

}  // namespace dvslam::core
