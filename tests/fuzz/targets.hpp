#pragma once
/// The fuzz targets: one function per decoder family, each taking arbitrary bytes. They are shared by
/// the libFuzzer binaries (fuzz_main.cpp, clang, DVSLAM_BUILD_FUZZERS=ON) and the seeded mutation test
/// (test_fuzz_decoders.cpp, any compiler, label unit).
///
/// Contract checked by every target: the decoder neither crashes nor throws anything but the
/// documented exception (ConfigError for configs), and it returns either a clean error (non-empty
/// kind and detail) or a valid result (finite numbers, consistent sizes, and it survives a re-encode /
/// use). A breach calls fail(), which throws fuzz::Violation (not a std::exception, so no decoder
/// catch-all can swallow it); libFuzzer reports the uncaught throw as a crash with the input.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace dvslam::fuzz {

struct Violation {
  std::string what;
};
[[noreturn]] void fail(const std::string& what);

/// CDR bytes → Fast DDS generated type (the PubSubType's deserialize, as a DataReader does) →
/// transport::Wire<T>::from_wire. Byte 0 selects the message type, the rest is the serialized payload
/// (with its 4-byte encapsulation header).
int wire(const std::uint8_t* data, std::size_t size);
/// YAML text → core::ConfigNode → every *Options::load of the common libraries and the filter factory.
int config(const std::uint8_t* data, std::size_t size);
/// Whole persisted files (envelope included) → checkpoint, vocabulary, place database and landmark
/// store loaders.
int persist_file(const std::uint8_t* data, std::size_t size);
/// Checkpoint payloads (checkpoint.proto bytes, no envelope) → checkpoint::decode → restore into a
/// pipeline of that filter kind and run a step.
int checkpoint(const std::uint8_t* data, std::size_t size);
/// Place files' payloads (place.proto bytes) in a valid envelope → Vocabulary / PlaceDatabase /
/// LandmarkDescriptorStore loaders, then one query on what was loaded. Byte 0 selects the loader.
int place(const std::uint8_t* data, std::size_t size);
/// Text files → the dataset readers (EuRoC ground truth and sensor.yaml, KITTI calib/poses/times, TUM,
/// odometry and pose CSV, MRCLAM tables). Byte 0 selects the reader.
int datasets(const std::uint8_t* data, std::size_t size);
/// A place database state folder → place::PlaceStore::open (snapshot + journal recovery), then a query,
/// an append and a re-open that must recover it. Byte 0: bits 0-3 = which of snapshot a, journal a,
/// snapshot b, journal b exist; bit 4 = rewrite the records' CRCs (so mutations get past the checksums);
/// bit 5 = a stale compaction temporary; bits 6-7 = the sequence numbers of a and b ((1, 2), (1, 3),
/// (2, 1), (1, 10^18 - 1)). Then each present file in that order as u32 LE length | bytes.
int place_store(const std::uint8_t* data, std::size_t size);

struct Target {
  const char* name;
  int (*fn)(const std::uint8_t*, std::size_t);
};
/// Inputs accepted by a decoder so far in this thread (valid results, not clean errors).
std::uint64_t accepted_inputs();

/// Every target, by name (the corpus folder tests/fuzz/corpus/<name>/ and the binary fuzz_<name>).
const std::vector<Target>& targets();

/// Seed inputs written by the targets' own encoders (used by dvslam-fuzz-seeds to create the committed
/// corpus): (file name, bytes).
std::vector<std::pair<std::string, std::string>> seeds(const std::string& target);

}  // namespace dvslam::fuzz
