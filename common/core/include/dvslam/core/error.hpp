#pragma once
/// Error types. Expected failures (bad input, degenerate geometry) are returned as Result<T>;
/// exceptions are for construction / configuration only (STYLE.md).
#include <stdexcept>
#include <string>
#include <utility>
#include <variant>

namespace dvslam::core {

/// Why a sample, file or value was rejected; `kind` is a short stable tag used for counters
/// (e.g. "nan", "size_mismatch", "out_of_order"), `detail` a human-readable explanation.
struct Error {
  std::string kind;
  std::string detail;
};

/// A value or an Error (a minimal std::expected, which C++20 lacks).
template <class T>
class Result {
 public:
  Result(T value) : v_(std::move(value)) {}  // NOLINT(google-explicit-constructor)
  Result(Error e) : v_(std::move(e)) {}      // NOLINT(google-explicit-constructor)
  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }
  T& value() & {
    if (!ok()) throw std::logic_error("Result::value() on error: " + error().kind + ": " + error().detail);
    return std::get<0>(v_);
  }
  const T& value() const& {
    if (!ok()) throw std::logic_error("Result::value() on error: " + error().kind + ": " + error().detail);
    return std::get<0>(v_);
  }
  T&& value() && {
    if (!ok()) throw std::logic_error("Result::value() on error: " + error().kind + ": " + error().detail);
    return std::get<0>(std::move(v_));
  }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  const Error& error() const { return std::get<1>(v_); }

 private:
  std::variant<T, Error> v_;
};

/// Result of an operation with no value.
struct Ok {};
using Status = Result<Ok>;

inline Error make_error(std::string kind, std::string detail) { return Error{std::move(kind), std::move(detail)}; }

/// A configuration problem: names the file, the key and the reason.
class ConfigError : public std::runtime_error {
 public:
  ConfigError(std::string file, std::string key, std::string reason)
      : std::runtime_error(file + ": key '" + key + "': " + reason),
        file_(std::move(file)),
        key_(std::move(key)),
        reason_(std::move(reason)) {}
  const std::string& file() const { return file_; }
  const std::string& key() const { return key_; }
  const std::string& reason() const { return reason_; }

 private:
  std::string file_, key_, reason_;
};

}  // namespace dvslam::core
