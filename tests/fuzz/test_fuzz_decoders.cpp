// Seeded mutation test of every decoder (the g++/Release counterpart of the libFuzzer binaries): each
// target of targets.hpp gets its committed corpus (tests/fuzz/corpus/<target>/) and then thousands of
// seeded random mutations of it — bit flips, truncation, insertion, deletion, duplicated chunks,
// numeric edge values (NaN, ±inf, huge, 0xffffffff lengths) and, for text formats, hostile tokens.
// Each input must give a clean error or a valid result (targets.hpp); a breach is reported with the
// input saved for replay (`fuzz_<target> <file>` or this test).
// DVSLAM_FUZZ_ITERATIONS overrides the number of mutations per target (place_store runs a fifth of them).
#include <gtest/gtest.h>

#include <iostream>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>

#include "targets.hpp"
#include "test_support.hpp"

using namespace dvslam;

namespace {

/// (file name, bytes) of the committed corpus of `target`.
std::vector<std::pair<std::string, std::string>> corpus(const std::string& target) {
  std::vector<std::pair<std::string, std::string>> out;
  const auto dir = std::filesystem::path(test::source_dir()) / "tests" / "fuzz" / "corpus" / target;
  std::error_code ec;
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec))
    if (e.is_regular_file()) files.push_back(e.path());
  std::sort(files.begin(), files.end());  // deterministic order
  for (const auto& p : files) {
    std::ifstream in(p, std::ios::binary);
    out.emplace_back(p.filename().string(), std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()));
  }
  return out;
}

class Mutator {
 public:
  Mutator(std::uint64_t seed, bool text) : rng_(seed), text_(text) {}

  std::string mutate(std::string s) {
    const int n = 1 + static_cast<int>(uniform(3));
    for (int i = 0; i < n; ++i) once(s);
    return s;
  }

 private:
  std::size_t uniform(std::size_t n) { return n == 0 ? 0 : std::uniform_int_distribution<std::size_t>(0, n - 1)(rng_); }
  std::size_t pos(const std::string& s) { return uniform(s.size() + 1); }
  template <class T>
  void overwrite(std::string& s, T v) {
    if (s.size() < sizeof(T)) return;
    const std::size_t p = uniform(s.size() - sizeof(T) + 1);
    std::memcpy(&s[p], &v, sizeof(T));
  }
  void once(std::string& s) {
    static const char* const kTokens[] = {"nan", "NaN", "-nan", "inf", "-inf", "1e400", "-1e309", "4.9e-324", "1e308",
                                          "99999999999999999999", "-9223372036854775808", "0x7fffffff", "-0", "", ",", ",,",
                                          " ", "\t", "\n", "\r\n", "#", ":", ": [", "{", "}", "[", "]", "- ", "&a ", "*a",
                                          "!!binary ", "'", "\"", "\\", "~", "null", "true", "1.5.3", "1e", "e5", ".", "+"};
    switch (uniform(text_ ? 9 : 8)) {
      case 0:  // bit flips
        if (!s.empty())
          for (std::size_t k = 1 + uniform(4); k > 0; --k) s[uniform(s.size())] ^= static_cast<char>(1u << uniform(8));
        break;
      case 1:  // random byte
        if (!s.empty()) s[uniform(s.size())] = static_cast<char>(uniform(256));
        break;
      case 2:  // truncate
        s.resize(uniform(s.size() + 1));
        break;
      case 3: {  // insert random bytes
        std::string ins(1 + uniform(8), '\0');
        for (auto& c : ins) c = static_cast<char>(uniform(256));
        s.insert(pos(s), ins);
        break;
      }
      case 4:  // delete a range
        if (!s.empty()) {
          const std::size_t p = uniform(s.size());
          s.erase(p, 1 + uniform(std::min<std::size_t>(s.size() - p, 32)));
        }
        break;
      case 5:  // duplicate a chunk
        if (!s.empty() && s.size() < 1 << 20) {
          const std::size_t p = uniform(s.size());
          const std::string chunk = s.substr(p, 1 + uniform(64));
          s.insert(pos(s), chunk);
        }
        break;
      case 6: {  // numeric edge values in binary
        switch (uniform(8)) {
          case 0: overwrite(s, std::numeric_limits<double>::quiet_NaN()); break;
          case 1: overwrite(s, std::numeric_limits<double>::infinity()); break;
          case 2: overwrite(s, -std::numeric_limits<double>::max()); break;
          case 3: overwrite(s, std::numeric_limits<float>::quiet_NaN()); break;
          case 4: overwrite(s, std::uint32_t{0xffffffffu}); break;
          case 5: overwrite(s, std::uint32_t{0x7fffffffu}); break;
          case 6: overwrite(s, std::uint64_t{~0ull}); break;
          default: overwrite(s, std::uint8_t{0xff}); break;
        }
        break;
      }
      case 7:  // byte 0 selects the decoder in several targets: try another one
        if (!s.empty()) s[0] = static_cast<char>(uniform(256));
        break;
      default: {  // text: hostile token, replacing a number-ish run or inserted
        const std::string tok = kTokens[uniform(sizeof(kTokens) / sizeof(kTokens[0]))];
        std::size_t p = pos(s);
        if (uniform(2) && p < s.size()) {
          std::size_t e = p;
          while (e < s.size() && (std::isalnum(static_cast<unsigned char>(s[e])) || s[e] == '.' || s[e] == '-' || s[e] == '+')) ++e;
          s.replace(p, e - p, tok);
        } else {
          s.insert(p, tok);
        }
        break;
      }
    }
  }

  std::mt19937_64 rng_;
  bool text_;
};

std::string hex_head(const std::string& s) {
  static const char* d = "0123456789abcdef";
  std::string out;
  for (std::size_t i = 0; i < std::min<std::size_t>(s.size(), 48); ++i) out += {d[(s[i] >> 4) & 15], d[s[i] & 15]};
  return out + (s.size() > 48 ? "..." : "");
}

int iterations() {
  if (const char* e = std::getenv("DVSLAM_FUZZ_ITERATIONS")) return std::max(0, std::atoi(e));
  return 10000;
}

}  // namespace

class FuzzDecoders : public ::testing::TestWithParam<std::string> {};

TEST_P(FuzzDecoders, CorpusAndSeededMutationsGiveCleanErrorsOrValidResults) {
  const std::string name = GetParam();
  const auto& all = fuzz::targets();
  auto it = std::find_if(all.begin(), all.end(), [&](const fuzz::Target& t) { return name == t.name; });
  ASSERT_NE(it, all.end());
  const auto seeds = corpus(name);
  ASSERT_FALSE(seeds.empty()) << "no corpus in tests/fuzz/corpus/" << name;
  const bool text = name == "config" || name == "datasets";
  Mutator m(std::hash<std::string>{}(name) ^ 0x5eed, text);
  int failures = 0;
  auto run = [&](const std::string& input, int iteration) {
    try {
      it->fn(reinterpret_cast<const std::uint8_t*>(input.data()), input.size());
    } catch (const fuzz::Violation& v) {
      if (++failures <= 5) {
        const std::string path = test::scratch_dir("fuzz-" + name + "-" + std::to_string(iteration)) + "/input";
        std::ofstream(path, std::ios::binary).write(input.data(), static_cast<std::streamsize>(input.size()));
        ADD_FAILURE() << name << " iteration " << iteration << ": " << v.what << "\n  input (" << input.size()
                      << " bytes) saved to " << path << ": " << hex_head(input);
      }
    } catch (const std::exception& e) {
      if (++failures <= 5) ADD_FAILURE() << name << " iteration " << iteration << ": uncaught " << e.what() << ": " << hex_head(input);
    }
  };
  // Every seed is accepted by its decoder (so mutations start from valid inputs), except regression
  // inputs (regress_*: former crashes, kept to stay rejected cleanly).
  for (std::size_t i = 0; i < seeds.size(); ++i) {
    const auto before = fuzz::accepted_inputs();
    run(seeds[i].second, -1 - static_cast<int>(i));
    if (seeds[i].first.rfind("regress_", 0) != 0) {
      EXPECT_GT(fuzz::accepted_inputs(), before) << name << ": seed " << seeds[i].first << " is not accepted by its decoder";
    }
  }
  const auto accepted_before = fuzz::accepted_inputs();
  // place_store writes a state folder, opens, appends and re-opens a store per input (≈ 0.5 ms of CPU,
  // ~10× the other targets): a fifth of the mutations keeps its share at about a second.
  const int n = name == "place_store" ? iterations() / 5 : iterations();
  for (int i = 0; i < n; ++i) {
    // Mostly mutate a seed; sometimes mutate the previous mutant further (deeper changes).
    static thread_local std::string last;
    const std::string& base = (i % 4 == 3 && !last.empty()) ? last : seeds[static_cast<std::size_t>(i) % seeds.size()].second;
    last = m.mutate(base);
    run(last, i);
  }
  const auto accepted = fuzz::accepted_inputs() - accepted_before;
  std::cerr << "[fuzz] " << name << ": " << n << " mutations, " << accepted << " accepted as valid, " << failures
            << " contract breaches\n";
  RecordProperty("mutations", n);
  RecordProperty("accepted", static_cast<int>(accepted));
  EXPECT_EQ(failures, 0) << name << ": " << failures << " of " << n << " mutated inputs broke the decoder contract";
}

INSTANTIATE_TEST_SUITE_P(Targets, FuzzDecoders,
                         ::testing::Values("wire", "config", "persist_file", "checkpoint", "place", "datasets", "place_store"),
                         [](const auto& param_info) { return param_info.param; });
