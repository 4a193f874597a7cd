// dvslam-fuzz-seeds: writes the seed corpus of every fuzz target (tests/fuzz/corpus/<target>/) from the
// decoders' own encoders, so the seeds stay valid when a format changes. The committed corpus is
// its output; rerun it after changing a schema.
#include <CLI/CLI.hpp>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "targets.hpp"

int main(int argc, char** argv) {
  CLI::App app{"Write the seed corpus of the dvslam fuzz targets (one folder per target)."};
  std::string out = "tests/fuzz/corpus";
  app.add_option("-o,--out", out, "corpus root (default tests/fuzz/corpus)");
  CLI11_PARSE(app, argc, argv);
  std::size_t files = 0;
  for (const auto& t : dvslam::fuzz::targets()) {
    const auto dir = std::filesystem::path(out) / t.name;
    std::filesystem::create_directories(dir);
    for (const auto& [name, bytes] : dvslam::fuzz::seeds(t.name)) {
      if (bytes.empty()) {
        std::cerr << "dvslam-fuzz-seeds: empty seed " << t.name << "/" << name << "\n";
        return 1;
      }
      std::ofstream f(dir / name, std::ios::binary | std::ios::trunc);
      f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
      ++files;
      // Every seed must pass its own target.
      try {
        t.fn(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
      } catch (const dvslam::fuzz::Violation& v) {
        std::cerr << "dvslam-fuzz-seeds: seed " << t.name << "/" << name << " breaks its target: " << v.what << "\n";
        return 1;
      }
    }
  }
  std::cerr << "dvslam-fuzz-seeds: wrote " << files << " seeds under " << out << "\n";
  return 0;
}
