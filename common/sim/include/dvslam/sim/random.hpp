#pragma once
/// Deterministic random numbers for the simulator: the same seed gives the same numbers on every
/// platform and standard library (std::uniform_*_distribution and std::normal_distribution are
/// implementation-defined, so the simulator never uses them).
#include <cmath>
#include <cstdint>
#include <numbers>

namespace dvslam::sim {

/// SplitMix64 step: a good 64-bit mixer, used to derive independent seeds from (seed, tag) pairs.
constexpr std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

/// A seed derived from a parent seed and a tag (e.g. a surface index or a time stamp).
constexpr std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t tag) {
  return splitmix64(splitmix64(seed) ^ (tag * 0xD1B54A32D192ED03ULL + 0x8CB92BA72F3D8DD7ULL));
}

/// xoshiro256** (Blackman & Vigna): fast, 256-bit state, seeded through SplitMix64.
class Rng {
 public:
  explicit Rng(std::uint64_t seed = 1) {
    std::uint64_t x = seed;
    for (auto& s : s_) {
      x = splitmix64(x);
      s = x;
    }
  }
  std::uint64_t next() {
    const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }
  /// Uniform in [0, 1).
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Uniform integer in [0, n) (n > 0).
  std::uint64_t below(std::uint64_t n) { return static_cast<std::uint64_t>(uniform() * static_cast<double>(n)) % n; }
  /// Standard normal (Box–Muller; one value per call, the pair's second value is discarded for
  /// simplicity and reproducibility).
  double normal() {
    double u1 = uniform();
    if (u1 < 1e-300) u1 = 1e-300;
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }
  double normal(double mean, double sigma) { return mean + sigma * normal(); }
  /// A fast approximately-normal value (Irwin–Hall sum of four 16-bit uniforms, unit variance),
  /// used for per-pixel image noise where Box–Muller would dominate the cost.
  float fast_normal() {
    const std::uint64_t r = next();
    const float sum = static_cast<float>(r & 0xFFFF) + static_cast<float>((r >> 16) & 0xFFFF) +
                      static_cast<float>((r >> 32) & 0xFFFF) + static_cast<float>(r >> 48);
    // Mean 4·32767.5, variance 4·(65536² − 1)/12.
    return (sum - 131070.0f) * (1.0f / 37837.2f);
  }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t s_[4];
};

}  // namespace dvslam::sim
