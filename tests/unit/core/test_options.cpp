// The one config idiom (core/options.hpp): a field's range and names are declared once and serve both
// the YAML loader and the check of options built in code.
#include <gtest/gtest.h>

#include <functional>
#include <limits>
#include <string>

#include "dvslam/core/options.hpp"

namespace dvslam::core {
namespace {

struct Sample {
  enum class Mode { kFast, kExact };
  static inline const EnumNames<Mode> kModeNames{{"fast", Mode::kFast}, {"exact", Mode::kExact}};
  double gain{0.5};
  int count{3};
  Mode mode{Mode::kFast};
  TimeNs wait_ns{300'000'000};
  double lo{1.0}, hi{2.0};
  struct Inner {
    double scale{1.0};
    template <class V>
    void fields(V& v) { v("scale", scale, Range{0.0, 10.0, false, true}); }
  } inner;
  template <class V>
  void fields(V& v) {
    v("gain", gain, Range{0.0, 1.0, true});
    v("count", count, Range{1, 100});
    v("mode", mode, kModeNames);
    v.seconds("wait_s", wait_ns, Range{0, 60});
    v("lo", lo);
    v("hi", hi);
    v.require(hi >= lo, "hi", "must be >= lo");
    v.child("inner", inner);
  }
};

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(Options, TheLoaderReadsEveryFieldWithItsRangeAndNames) {
  auto n = ConfigNode::from_string("gain: 0.25\ncount: 7\nmode: exact\nwait_s: 0.3\ninner: {scale: 4}\n", "f.yaml");
  Sample s;
  load_options(n, s);
  n.finish();
  EXPECT_DOUBLE_EQ(s.gain, 0.25);
  EXPECT_EQ(s.count, 7);
  EXPECT_EQ(s.mode, Sample::Mode::kExact);
  EXPECT_EQ(s.wait_ns, 300'000'000);  // rounded, not truncated to 299999999
  EXPECT_DOUBLE_EQ(s.inner.scale, 4.0);
  EXPECT_NE(n.effective().find("inner.scale: 4"), std::string::npos);

  for (const char* bad : {"gain: 1.0\n", "count: 0\n", "mode: slow\n", "wait_s: 61\n", "inner: {scale: 0}\n", "lo: 3\n"}) {
    auto b = ConfigNode::from_string(bad, "f.yaml");
    Sample t;
    const std::string e = error_of([&] { load_options(b, t); });
    EXPECT_NE(e.find("f.yaml"), std::string::npos) << bad << ": " << e;
  }
  auto b = ConfigNode::from_string("mode: slow\n", "f.yaml");
  Sample t;
  const std::string e = error_of([&] { load_options(b, t); });
  EXPECT_NE(e.find("'mode'"), std::string::npos) << e;
  EXPECT_NE(e.find("exact"), std::string::npos) << e;  // the accepted names are listed
}

TEST(Options, TheCheckerRefusesWhatTheLoaderWouldWithTheSameRanges) {
  EXPECT_NO_THROW(check_options(Sample{}, "sample"));  // the defaults are in range
  auto refused = [](auto change, const std::string& key) {
    Sample s;
    change(s);
    const std::string e = error_of([&] { check_options(s, "sample"); });
    EXPECT_NE(e.find("sample"), std::string::npos) << key << ": " << e;
    EXPECT_NE(e.find("'" + key + "'"), std::string::npos) << key << ": " << e;
  };
  refused([](Sample& s) { s.gain = 1.0; }, "gain");
  refused([](Sample& s) { s.gain = std::numeric_limits<double>::quiet_NaN(); }, "gain");
  refused([](Sample& s) { s.count = 101; }, "count");
  refused([](Sample& s) { s.mode = static_cast<Sample::Mode>(7); }, "mode");
  refused([](Sample& s) { s.wait_ns = 61'000'000'000; }, "wait_s");
  refused([](Sample& s) { s.lo = 5; }, "hi");
  Sample s;
  s.inner.scale = 0.0;
  const std::string e = error_of([&] { check_options(s, "sample"); });
  EXPECT_NE(e.find("sample.inner"), std::string::npos) << e;
}

TEST(Options, EnumNamesRoundTrip) {
  EXPECT_EQ(enum_name(Sample::kModeNames, Sample::Mode::kExact), "exact");
  EXPECT_EQ(enum_name(Sample::kModeNames, static_cast<Sample::Mode>(9)), "?");
  EXPECT_EQ(range_text(Range{0.0, 1.0, true}), "[0, 1)");
  EXPECT_EQ(range_text(Range{0.0, 1.0, false, true}), "(0, 1]");
}

}  // namespace
}  // namespace dvslam::core
