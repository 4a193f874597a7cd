#pragma once
/// Versioned, checksummed files written atomically (DESIGN.md "Persistence and restart").
///
/// On disk: "DVSLAMF1" | u64 LE envelope length | FileEnvelope (protobuf) | u32 LE CRC-32C(envelope).
/// A file is written to a temporary sibling, fsync'd, renamed over the target and the directory
/// fsync'd, so a crash leaves either the old or the new file, never a half-written one. Reading checks
/// the magic, the length, both checksums, the kind and the version before returning any payload.
#include <cstdint>
#include <string>
#include <vector>

#include "dvslam/core/error.hpp"
#include "dvslam/core/time.hpp"

namespace dvslam::persist {

/// CRC-32C (Castagnoli), software table implementation.
std::uint32_t crc32c(const void* data, std::size_t size, std::uint32_t seed = 0);

struct FileInfo {
  std::string kind;
  std::uint32_t schema_version{0};
  core::TimeNs written_wall_ns{0};
  std::string writer;
  std::uint64_t file_size{0};
};

/// Write `payload` as a file of `kind` / `schema_version`, atomically. Errors: "io".
core::Status write_file_atomic(const std::string& path, const std::string& kind, std::uint32_t schema_version,
                               const std::string& payload, const std::string& writer = "dvslam");

/// Write raw `bytes` to `path` the same atomic way (temp sibling, fsync, rename, fsync of the folder),
/// for formats with their own framing. Errors: "io".
core::Status write_bytes_atomic(const std::string& path, const std::string& bytes);

/// Read and verify a file. `kind` must match; versions above `max_version` are rejected (written by a
/// newer program). Errors (Error::kind): "io", "bad_magic", "truncated", "checksum", "parse",
/// "wrong_kind", "version".
core::Result<std::string> read_file_verified(const std::string& path, const std::string& kind, std::uint32_t max_version,
                                             FileInfo* info = nullptr);

/// Serialize / parse a protobuf message through the envelope (any type with SerializeToString /
/// ParseFromString, i.e. google::protobuf::Message).
template <class Msg>
core::Status write_message(const std::string& path, const std::string& kind, std::uint32_t version, const Msg& msg,
                           const std::string& writer = "dvslam") {
  std::string bytes;
  if (!msg.SerializeToString(&bytes)) return core::make_error("serialize", "cannot serialize " + kind);
  return write_file_atomic(path, kind, version, bytes, writer);
}

template <class Msg>
core::Result<Msg> read_message(const std::string& path, const std::string& kind, std::uint32_t max_version,
                               FileInfo* info = nullptr) {
  auto payload = read_file_verified(path, kind, max_version, info);
  if (!payload) return payload.error();
  Msg msg;
  if (!msg.ParseFromString(*payload)) return core::make_error("parse", path + ": payload is not a valid " + kind);
  return msg;
}

/// Files in `dir` whose name starts with `prefix`, newest first (by name, which callers make
/// sortable, e.g. prefix + zero-padded sequence number).
std::vector<std::string> list_files(const std::string& dir, const std::string& prefix);

/// Keep the newest `keep` files of `prefix` in `dir`, delete the others. Returns the number removed.
int prune_files(const std::string& dir, const std::string& prefix, int keep);

}  // namespace dvslam::persist
