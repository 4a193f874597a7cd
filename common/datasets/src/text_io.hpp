#pragma once
// Internal helpers of the dataset readers: strict number parsing, line splitting, file writing.
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "dvslam/core/error.hpp"
#include "dvslam/core/time.hpp"

namespace dvslam::datasets::io {

/// Whole file as text; Error "io" if it cannot be read.
core::Result<std::string> read_text(const std::string& path);
/// Lines without their terminators ("\r\n" or "\n").
std::vector<std::string_view> split_lines(std::string_view text);
/// Fields separated by any of `seps` (runs of whitespace count as one separator when seps is " \t");
/// fields are trimmed.
std::vector<std::string_view> split_fields(std::string_view line, std::string_view seps);
std::string_view trim(std::string_view s);
/// Strict parses: the whole field must be a finite number / integer.
std::optional<double> parse_double(std::string_view s);
std::optional<std::int64_t> parse_int(std::string_view s);
/// Seconds (decimal, e.g. "1403715273.262142976", or scientific "1.403715529112143517e+09") to ns.
/// The decimal form is converted exactly (no double rounding).
std::optional<core::TimeNs> parse_seconds_ns(std::string_view s);
/// "t.fffffffff" with 9 decimals: exact inverse of parse_seconds_ns.
std::string format_seconds_ns(core::TimeNs t_ns);
/// "<file>:<line>: <what>" errors of kind "parse".
core::Error parse_error(const std::string& path, std::size_t line, const std::string& what);
/// Write `text` to `path` (through a temporary file and a rename, so readers never see half a file).
core::Status write_text(const std::string& path, const std::string& text);

}  // namespace dvslam::datasets::io
