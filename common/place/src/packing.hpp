#pragma once
// Little-endian packing of arrays into protobuf `bytes` fields (place.proto). The project targets
// little-endian hosts (x86-64, AArch64), so packing is a memcpy; the static_assert keeps it honest.
#include <bit>
#include <cstring>
#include <string>
#include <vector>

namespace dvslam::place::detail {

static_assert(std::endian::native == std::endian::little, "place files are little-endian; add byte swapping");

template <class T>
std::string pack(const T* data, std::size_t n) {
  return std::string(reinterpret_cast<const char*>(data), n * sizeof(T));
}
template <class T>
std::string pack(const std::vector<T>& v) {
  return pack(v.data(), v.size());
}

/// Unpack `bytes` into exactly `n` elements; false if the size is not n * sizeof(T).
template <class T>
bool unpack(const std::string& bytes, std::size_t n, std::vector<T>& out) {
  if (bytes.size() != n * sizeof(T)) return false;
  out.resize(n);
  if (n > 0) std::memcpy(static_cast<void*>(out.data()), bytes.data(), bytes.size());
  return true;
}

}  // namespace dvslam::place::detail
