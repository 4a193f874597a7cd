// libFuzzer entry point for one target of targets.hpp (DVSLAM_FUZZ_TARGET names the function).
#include "targets.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return dvslam::fuzz::DVSLAM_FUZZ_TARGET(data, size);
}
