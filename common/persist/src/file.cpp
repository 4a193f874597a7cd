#include "dvslam/persist/file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "envelope.pb.h"

namespace dvslam::persist {
namespace {

constexpr char kMagic[8] = {'D', 'V', 'S', 'L', 'A', 'M', 'F', '1'};
constexpr std::uint64_t kMaxEnvelope = 4ull << 30;  // 4 GiB: anything larger is corrupt

/// Slicing-by-8 tables for CRC-32C (reflected polynomial 0x82F63B78): table[0] is the classic
/// byte table, table[k][b] the CRC of byte b followed by k zero bytes.
std::array<std::array<std::uint32_t, 256>, 8> make_tables() {
  std::array<std::array<std::uint32_t, 256>, 8> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? (0x82F63B78u ^ (c >> 1)) : (c >> 1);
    t[0][i] = c;
  }
  for (std::uint32_t i = 0; i < 256; ++i)
    for (int k = 1; k < 8; ++k) t[k][i] = (t[k - 1][i] >> 8) ^ t[0][t[k - 1][i] & 0xff];
  return t;
}

void put_u64(std::string& s, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
void put_u32(std::string& s, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
std::uint64_t get_u64(const char* p) {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<std::uint64_t>(static_cast<unsigned char>(p[i])) << (8 * i);
  return v;
}
std::uint32_t get_u32(const char* p) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(static_cast<unsigned char>(p[i])) << (8 * i);
  return v;
}

core::Error io_error(const std::string& what, const std::string& path) {
  return core::make_error("io", what + " '" + path + "': " + std::strerror(errno));
}

}  // namespace

std::uint32_t crc32c(const void* data, std::size_t size, std::uint32_t seed) {
  static const auto t = make_tables();
  const auto* p = static_cast<const unsigned char*>(data);
  std::uint32_t c = ~seed;
  // 8 bytes per step (slicing-by-8), then the tail byte by byte.
  while (size >= 8) {
    const std::uint32_t lo = c ^ (static_cast<std::uint32_t>(p[0]) | static_cast<std::uint32_t>(p[1]) << 8 |
                                  static_cast<std::uint32_t>(p[2]) << 16 | static_cast<std::uint32_t>(p[3]) << 24);
    c = t[7][lo & 0xff] ^ t[6][(lo >> 8) & 0xff] ^ t[5][(lo >> 16) & 0xff] ^ t[4][lo >> 24] ^ t[3][p[4]] ^ t[2][p[5]] ^
        t[1][p[6]] ^ t[0][p[7]];
    p += 8;
    size -= 8;
  }
  while (size--) c = t[0][(c ^ *p++) & 0xff] ^ (c >> 8);
  return ~c;
}

core::Status write_file_atomic(const std::string& path, const std::string& kind, std::uint32_t schema_version,
                               const std::string& payload, const std::string& writer) {
  pb::FileEnvelope env;
  env.set_kind(kind);
  env.set_schema_version(schema_version);
  env.set_written_wall_ns(core::wall_now_ns());
  env.set_writer(writer);
  env.set_payload_crc32c(crc32c(payload.data(), payload.size()));
  env.set_payload(payload);
  std::string body;
  if (!env.SerializeToString(&body)) return core::make_error("serialize", "cannot serialize envelope for " + path);
  std::string file(kMagic, sizeof(kMagic));
  put_u64(file, body.size());
  file += body;
  put_u32(file, crc32c(body.data(), body.size()));
  return write_bytes_atomic(path, file);
}

core::Status write_bytes_atomic(const std::string& path, const std::string& file) {
  const std::filesystem::path target(path);
  std::error_code ec;
  if (target.has_parent_path()) std::filesystem::create_directories(target.parent_path(), ec);
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return io_error("cannot create", tmp);
  std::size_t off = 0;
  while (off < file.size()) {
    const ssize_t n = ::write(fd, file.data() + off, file.size() - off);
    if (n < 0) {
      if (errno == EINTR) continue;
      auto e = io_error("cannot write", tmp);
      ::close(fd);
      ::unlink(tmp.c_str());
      return e;
    }
    off += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0) {
    auto e = io_error("cannot fsync", tmp);
    ::close(fd);
    ::unlink(tmp.c_str());
    return e;
  }
  ::close(fd);
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    auto e = io_error("cannot rename to", path);
    ::unlink(tmp.c_str());
    return e;
  }
  const std::string dir = target.has_parent_path() ? target.parent_path().string() : ".";
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  return core::Ok{};
}

core::Result<std::string> read_file_verified(const std::string& path, const std::string& kind,
                                             std::uint32_t max_version, FileInfo* info) {
  std::error_code ec;
  if (std::filesystem::exists(path, ec) && !std::filesystem::is_regular_file(path, ec))
    return core::make_error("io", path + ": not a regular file");
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) return io_error("cannot open", path);
  // One read into a buffer of the file's size (no stream-buffer growth and copies: large vocabularies).
  const std::streamoff size = in.tellg();
  if (size < 0) return io_error("cannot read", path);
  if (static_cast<std::uint64_t>(size) > kMaxEnvelope + 64)
    return core::make_error("truncated", path + ": implausible size (not a dvslam file)");
  std::string file(static_cast<std::size_t>(size), '\0');
  in.seekg(0);
  if (size > 0 && !in.read(file.data(), size)) return io_error("cannot read", path);
  if (file.size() < sizeof(kMagic) || std::memcmp(file.data(), kMagic, sizeof(kMagic)) != 0)
    return core::make_error("bad_magic", path + ": not a dvslam file (bad magic)");
  if (file.size() < sizeof(kMagic) + 8 + 4) return core::make_error("truncated", path + ": truncated header");
  const std::uint64_t len = get_u64(file.data() + sizeof(kMagic));
  if (len > kMaxEnvelope) return core::make_error("truncated", path + ": implausible length (corrupt header)");
  if (file.size() != sizeof(kMagic) + 8 + len + 4)
    return core::make_error("truncated", path + ": size " + std::to_string(file.size()) +
                                             " does not match header (expected " +
                                             std::to_string(sizeof(kMagic) + 8 + len + 4) + ")");
  const char* body = file.data() + sizeof(kMagic) + 8;
  if (crc32c(body, len) != get_u32(body + len))
    return core::make_error("checksum", path + ": checksum mismatch (corrupt file)");
  pb::FileEnvelope env;
  if (!env.ParseFromArray(body, static_cast<int>(len)))
    return core::make_error("parse", path + ": cannot parse envelope");
  if (crc32c(env.payload().data(), env.payload().size()) != env.payload_crc32c())
    return core::make_error("checksum", path + ": payload checksum mismatch");
  if (env.kind() != kind)
    return core::make_error("wrong_kind", path + ": holds '" + env.kind() + "', expected '" + kind + "'");
  if (env.schema_version() > max_version)
    return core::make_error("version", path + ": schema version " + std::to_string(env.schema_version()) +
                                           " is newer than supported " + std::to_string(max_version));
  if (info) {
    info->kind = env.kind();
    info->schema_version = env.schema_version();
    info->written_wall_ns = env.written_wall_ns();
    info->writer = env.writer();
    info->file_size = file.size();
  }
  return std::move(*env.mutable_payload());
}

std::vector<std::string> list_files(const std::string& dir, const std::string& prefix) {
  std::vector<std::string> out;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind(prefix, 0) == 0 && name.find(".tmp.") == std::string::npos && e.is_regular_file())
      out.push_back(e.path().string());
  }
  std::sort(out.rbegin(), out.rend());
  return out;
}

int prune_files(const std::string& dir, const std::string& prefix, int keep) {
  auto files = list_files(dir, prefix);
  int removed = 0;
  for (std::size_t i = static_cast<std::size_t>(std::max(keep, 0)); i < files.size(); ++i) {
    std::error_code ec;
    if (std::filesystem::remove(files[i], ec)) ++removed;
  }
  return removed;
}

}  // namespace dvslam::persist
