#include "fuzz_common.hpp"

namespace dvslam::fuzz {

const std::vector<Target>& targets() {
  static const std::vector<Target> t = {{"wire", &wire},         {"config", &config}, {"persist_file", &persist_file},
                                        {"checkpoint", &checkpoint}, {"place", &place},   {"datasets", &datasets},
                                        {"place_store", &place_store}};
  return t;
}

std::uint64_t accepted_inputs() { return detail::accepted(); }

std::vector<std::pair<std::string, std::string>> seeds(const std::string& target) {
  if (target == "wire") return detail::seeds_wire();
  if (target == "config") return detail::seeds_config();
  if (target == "datasets") return detail::seeds_datasets();
  if (target == "place_store") return detail::seeds_place_store();
  return detail::seeds_files(target);
}

}  // namespace dvslam::fuzz
