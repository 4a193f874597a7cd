#include <gtest/gtest.h>

#include "dvslam/core/config.hpp"

using namespace dvslam::core;

namespace {
struct FilterOptions {
  double gamma{0.1};
  int max_active{15};
  std::string pinv{"basic"};
  bool verbose{false};
  std::vector<double> psi{0.1, 0.1, 0.1};
  void load(ConfigNode& n) {
    n.get("gamma", gamma, Range{0.0, 1.0, /*hi_open=*/true});
    n.get("max_active", max_active, Range{1, 1000});
    n.get("pinv", pinv, {"basic", "covariance"});
    n.get("verbose", verbose);
    n.get("psi", psi);
    if (psi.size() != 3) n.fail("psi", "expected 3 values, got " + std::to_string(psi.size()));
  }
};

std::string error_of(const std::string& yaml) {
  try {
    auto root = ConfigNode::from_string(yaml, "test.yaml");
    FilterOptions o;
    auto c = root.child("filter");
    o.load(c);
    root.finish();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Config, ReadsValuesAndKeepsDefaults) {
  auto root = ConfigNode::from_string("filter:\n  gamma: 0.5\n  psi: [1, 2, 3]\n", "x.yaml");
  FilterOptions o;
  auto c = root.child("filter");
  o.load(c);
  root.finish();
  EXPECT_DOUBLE_EQ(o.gamma, 0.5);
  EXPECT_EQ(o.max_active, 15);
  EXPECT_EQ(o.pinv, "basic");
  EXPECT_EQ(o.psi, (std::vector<double>{1, 2, 3}));
}

TEST(Config, UnknownKeyNamesFileAndKey) {
  EXPECT_EQ(error_of("filter:\n  gama: 0.5\n"), "test.yaml: key 'filter.gama': unknown key");
  EXPECT_EQ(error_of("filtre: {}\n"), "test.yaml: key 'filtre': unknown key");
}

TEST(Config, WrongTypeIsReported) {
  EXPECT_EQ(error_of("filter:\n  gamma: fast\n"), "test.yaml: key 'filter.gamma': wrong type: expected a number, got 'fast'");
  EXPECT_EQ(error_of("filter:\n  max_active: 2.5\n"),
            "test.yaml: key 'filter.max_active': wrong type: expected an integer, got '2.5'");
  EXPECT_EQ(error_of("filter:\n  verbose: maybe\n"), "test.yaml: key 'filter.verbose': wrong type: expected a boolean, got 'maybe'");
  EXPECT_EQ(error_of("filter:\n  psi: 3\n"), "test.yaml: key 'filter.psi': wrong type: expected a list, got '3'");
  EXPECT_EQ(error_of("filter: 3\n"), "test.yaml: key 'filter': wrong type: expected a mapping");
}

TEST(Config, OutOfRangeAndChoices) {
  EXPECT_NE(error_of("filter:\n  gamma: 1.0\n").find("key 'filter.gamma': value 1.0 out of range [0, 1)"),
            std::string::npos);
  EXPECT_NE(error_of("filter:\n  max_active: 0\n").find("out of range"), std::string::npos);
  EXPECT_EQ(error_of("filter:\n  pinv: magic\n"),
            "test.yaml: key 'filter.pinv': invalid value 'magic' (expected one of: basic, covariance)");
  EXPECT_EQ(error_of("filter:\n  psi: [1, 2]\n"), "test.yaml: key 'filter.psi': expected 3 values, got 2");
}

TEST(Config, ParseErrorsAndMissingFiles) {
  EXPECT_NE(error_of("filter: [unclosed\n").find("test.yaml: key '<file>': YAML parse error"), std::string::npos);
  EXPECT_THROW(ConfigNode::load_file("/nonexistent/dvslam.yaml"), ConfigError);
  EXPECT_NE(error_of("- a\n- b\n").find("top level must be a mapping"), std::string::npos);
}

TEST(Config, RequireMissingKey) {
  auto root = ConfigNode::from_string("a: 1\n", "r.yaml");
  int b = 0;
  try {
    root.require("b", b);
    FAIL() << "expected ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "b");
    EXPECT_EQ(e.reason(), "missing required key");
  }
}

TEST(Config, EffectiveValuesListDefaultsAndFileValues) {
  auto root = ConfigNode::from_string("filter:\n  gamma: 0.25\n", "e.yaml");
  FilterOptions o;
  auto c = root.child("filter");
  o.load(c);
  const std::string eff = root.effective();
  EXPECT_NE(eff.find("filter.gamma: 0.25\n"), std::string::npos) << eff;
  EXPECT_NE(eff.find("filter.max_active: 15  (default)\n"), std::string::npos) << eff;
  EXPECT_NE(eff.find("filter.psi: [0.1, 0.1, 0.1]  (default)\n"), std::string::npos) << eff;
}

TEST(Config, EnumsByName) {
  enum class Mode { kA, kB, kC };
  const std::vector<std::pair<std::string, Mode>> names{{"a", Mode::kA}, {"b", Mode::kB}, {"c", Mode::kC}};
  auto root = ConfigNode::from_string("mode: c\nother: b\nbad: d\n", "e.yaml");
  Mode m = Mode::kA, kept = Mode::kB, wrong = Mode::kA;
  EXPECT_TRUE(root.get_enum("mode", m, names));
  EXPECT_EQ(m, Mode::kC);
  EXPECT_FALSE(root.get_enum("absent", kept, names));
  EXPECT_EQ(kept, Mode::kB) << "a missing key keeps the default";
  try {
    root.get_enum("bad", wrong, names);
    ADD_FAILURE() << "'d' was accepted";
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("bad"), std::string::npos) << what;
    EXPECT_NE(what.find("a, b, c"), std::string::npos) << "the accepted names are listed: " << what;
  }
  EXPECT_EQ(wrong, Mode::kA);
  EXPECT_NE(root.effective().find("mode: c"), std::string::npos) << root.effective();
}
