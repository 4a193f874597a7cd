#include "text_io.hpp"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace dvslam::datasets::io {

core::Result<std::string> read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return core::make_error("io", path + ": cannot open file");
  std::stringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return core::make_error("io", path + ": read error");
  return ss.str();
}

std::vector<std::string_view> split_lines(std::string_view text) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(start, end - start);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    out.push_back(line);
    start = end + 1;
  }
  return out;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> split_fields(std::string_view line, std::string_view seps) {
  std::vector<std::string_view> out;
  const bool whitespace = seps.find_first_not_of(" \t") == std::string_view::npos;
  std::size_t i = 0;
  if (whitespace) {
    while (i < line.size()) {
      while (i < line.size() && seps.find(line[i]) != std::string_view::npos) ++i;
      if (i >= line.size()) break;
      std::size_t j = i;
      while (j < line.size() && seps.find(line[j]) == std::string_view::npos) ++j;
      out.push_back(line.substr(i, j - i));
      i = j;
    }
    return out;
  }
  while (true) {
    const std::size_t j = line.find_first_of(seps, i);
    out.push_back(trim(line.substr(i, j == std::string_view::npos ? std::string_view::npos : j - i)));
    if (j == std::string_view::npos) break;
    i = j + 1;
  }
  return out;
}

std::optional<double> parse_double(std::string_view s) {
  s = trim(s);
  if (s.empty()) return std::nullopt;
  if (s.front() == '+') s.remove_prefix(1);
  double v = 0;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

std::optional<std::int64_t> parse_int(std::string_view s) {
  s = trim(s);
  if (s.empty()) return std::nullopt;
  if (s.front() == '+') s.remove_prefix(1);
  std::int64_t v = 0;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size()) return std::nullopt;
  return v;
}

std::optional<core::TimeNs> parse_seconds_ns(std::string_view s) {
  s = trim(s);
  if (s.empty()) return std::nullopt;
  if (s.find_first_of("eE") != std::string_view::npos) {
    // Scientific notation: through long double (exact to ≈ 0.1 µs for epoch-scale stamps).
    std::string tmp(s);
    errno = 0;
    char* end = nullptr;
    const long double v = std::strtold(tmp.c_str(), &end);
    if (errno != 0 || end != tmp.c_str() + tmp.size() || !std::isfinite(static_cast<double>(v))) return std::nullopt;
    return static_cast<core::TimeNs>(std::llround(v * 1e9L));
  }
  bool neg = false;
  if (s.front() == '-' || s.front() == '+') {
    neg = s.front() == '-';
    s.remove_prefix(1);
  }
  const std::size_t dot = s.find('.');
  const std::string_view ip = s.substr(0, dot);
  std::string_view fp = dot == std::string_view::npos ? std::string_view() : s.substr(dot + 1);
  if (ip.empty() && fp.empty()) return std::nullopt;
  std::int64_t sec = 0;
  if (!ip.empty()) {
    const auto [p, ec] = std::from_chars(ip.data(), ip.data() + ip.size(), sec);
    if (ec != std::errc() || p != ip.data() + ip.size() || sec < 0) return std::nullopt;
  }
  std::int64_t frac = 0;
  int digits = 0;
  for (char c : fp) {
    if (c < '0' || c > '9') return std::nullopt;
    if (digits < 9) {
      frac = frac * 10 + (c - '0');
      ++digits;
    }
  }
  while (digits < 9) {
    frac *= 10;
    ++digits;
  }
  if (sec > 9'000'000'000LL) return std::nullopt;
  const core::TimeNs t = sec * core::kNsPerSec + frac;
  return neg ? -t : t;
}

std::string format_seconds_ns(core::TimeNs t_ns) {
  const bool neg = t_ns < 0;
  const core::TimeNs a = neg ? -t_ns : t_ns;
  char buf[48];
  std::snprintf(buf, sizeof buf, "%s%lld.%09lld", neg ? "-" : "", static_cast<long long>(a / core::kNsPerSec),
                static_cast<long long>(a % core::kNsPerSec));
  return buf;
}

core::Error parse_error(const std::string& path, std::size_t line, const std::string& what) {
  return core::make_error("parse", path + ":" + std::to_string(line) + ": " + what);
}

core::Status write_text(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return core::make_error("io", tmp + ": cannot create file");
    out << text;
    out.flush();
    if (!out) return core::make_error("io", tmp + ": write error");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) return core::make_error("io", path + ": rename failed: " + ec.message());
  return core::Ok{};
}

}  // namespace dvslam::datasets::io
