// The launcher's supervisor: starts services, prefixes their output, ends a run when the sources
// finish, restarts a crashed service with back-off, escalates to SIGKILL, reports exit codes.
#include <gtest/gtest.h>

#include <csignal>
#include <fstream>
#include <optional>
#include <sstream>

#include "dvslam/launcher/deployment.hpp"
#include "dvslam/launcher/supervisor.hpp"
#include "test_support.hpp"

using namespace dvslam;
using namespace dvslam::launcher;

namespace {
std::string write_deployment(const std::string& dir, const std::string& body) {
  const std::string path = dir + "/deploy.yaml";
  std::ofstream(path) << body;
  return path;
}
const std::string kFake = test::binary_dir() + "/tests/fake_service";

ServiceReport report_of(const Supervisor& s, const std::string& name) {
  for (const auto& r : s.reports())
    if (r.name == name) return r;
  return {};
}
}  // namespace

TEST(Launcher, SourceEndsRunWorkersStopCleanly) {
  const auto dir = test::scratch_dir("launcher1");
  const auto path = write_deployment(dir, "deployment: {name: t, stop_timeout_s: 5}\nservices:\n"
                                          "  - {name: cam, program: " + kFake + ", role: source, env: {FAKE_MODE: source}}\n"
                                          "  - {name: est, program: " + kFake + ", env: {FAKE_MODE: worker}}\n");
  std::ostringstream out;
  Supervisor::Options o;
  o.out = &out;
  o.log_dir = dir + "/logs";
  Supervisor s(Deployment::load(path), o);
  s.start();
  for (int i = 0; i < 100 && !s.sources_done(); ++i) s.poll(50);
  ASSERT_TRUE(s.sources_done()) << out.str();
  EXPECT_TRUE(s.stop_all()) << out.str();
  EXPECT_EQ(report_of(s, "cam").last_exit_code, 0);
  EXPECT_EQ(report_of(s, "est").last_exit_code, 0);
  EXPECT_EQ(report_of(s, "est").restarts, 0);
  const std::string log = out.str();
  EXPECT_NE(log.find("[cam] hello from cam mode source"), std::string::npos) << log;
  EXPECT_NE(log.find("[cam] frame 2"), std::string::npos);
  EXPECT_NE(log.find("[cam] epoch set"), std::string::npos);  // stderr is collected too, with the common epoch
  EXPECT_NE(log.find("[est] est stopping cleanly"), std::string::npos) << log;
  std::ifstream f(dir + "/logs/est.log");
  std::string first;
  std::getline(f, first);
  EXPECT_EQ(first, "hello from est mode worker restart 0");
}

TEST(Launcher, RestartsACrashedServiceWithBackoff) {
  const auto dir = test::scratch_dir("launcher2");
  const auto path = write_deployment(dir, "deployment: {name: t}\nservices:\n"
                                          "  - {name: est, program: " + kFake + ", env: {FAKE_MODE: crash_once}}\n");
  std::ostringstream out;
  Supervisor::Options o;
  o.out = &out;
  Supervisor s(Deployment::load(path), o);
  s.start();
  for (int i = 0; i < 60 && report_of(s, "est").restarts == 0; ++i) s.poll(50);
  for (int i = 0; i < 40 && !report_of(s, "est").running; ++i) s.poll(50);  // back-off 0.5 s then restart
  const auto r = report_of(s, "est");
  EXPECT_EQ(r.restarts, 1) << out.str();
  EXPECT_TRUE(r.running) << out.str();
  ASSERT_EQ(r.exit_codes.size(), 1u);
  EXPECT_EQ(r.exit_codes[0], 128 + SIGABRT);
  EXPECT_TRUE(s.stop_all());
  EXPECT_NE(out.str().find("hello from est mode crash_once restart 1"), std::string::npos) << out.str();
}

TEST(Launcher, KillsAServiceThatIgnoresSigterm) {
  const auto dir = test::scratch_dir("launcher3");
  const auto path = write_deployment(dir, "deployment: {name: t, stop_timeout_s: 0.5}\nservices:\n"
                                          "  - {name: mule, program: " + kFake + ", env: {FAKE_MODE: stubborn}, restart: never}\n");
  std::ostringstream out;
  Supervisor::Options o;
  o.out = &out;
  Supervisor s(Deployment::load(path), o);
  s.start();
  for (int i = 0; i < 10; ++i) s.poll(30);
  EXPECT_FALSE(s.stop_all());
  EXPECT_EQ(report_of(s, "mule").last_exit_code, 128 + SIGKILL);
  EXPECT_NE(out.str().find("SIGKILL"), std::string::npos);
}

TEST(Launcher, SignalServiceKillsOneProcessAndItComesBack) {
  const auto dir = test::scratch_dir("launcher4");
  const auto path = write_deployment(dir, "deployment: {name: t}\nservices:\n"
                                          "  - {name: est, program: " + kFake + ", env: {FAKE_MODE: worker}}\n");
  std::ostringstream out;
  Supervisor::Options o;
  o.out = &out;
  Supervisor s(Deployment::load(path), o);
  s.start();
  for (int i = 0; i < 10; ++i) s.poll(30);
  const pid_t first = report_of(s, "est").pid;
  ASSERT_TRUE(s.signal_service("est", SIGKILL));
  for (int i = 0; i < 60 && !(report_of(s, "est").running && report_of(s, "est").pid != first); ++i) s.poll(50);
  EXPECT_NE(report_of(s, "est").pid, first);
  EXPECT_EQ(report_of(s, "est").restarts, 1);
  EXPECT_TRUE(s.stop_all());
}

TEST(Launcher, DeploymentErrorsNameFileAndKey) {
  const auto dir = test::scratch_dir("launcher5");
  auto err = [&](const std::string& body) {
    try {
      Deployment::load(write_deployment(dir, body));
    } catch (const core::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(err("services:\n  - {name: a}\n").find("key 'program': missing required key"), std::string::npos);
  EXPECT_NE(err("services:\n  - {name: a, program: x, restrat: never}\n").find("key 'restrat': unknown key"), std::string::npos);
  EXPECT_NE(err("services:\n  - {name: a, program: x, config: nope.yaml}\n").find("does not exist"), std::string::npos);
  EXPECT_NE(err("services:\n  - {name: a, program: x}\n  - {name: a, program: y}\n").find("duplicate service name"),
            std::string::npos);
  EXPECT_NE(err("services: 3\n").find("expected a list"), std::string::npos);
}

// Issue 19: a monocular front-end with a stereo estimator (or the other way round) on the same
// features topic is refused at start, naming the estimator's config and key; matching kinds load.
TEST(Launcher, RefusesEstimatorsOfTheOtherObservationKindThanTheFrontEnd) {
  const auto dir = test::scratch_dir("launcher_kinds");
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir + "/" + name) << text;
  };
  write("fe_mono.yaml", "feature_frontend: {mono: true}\n");
  write("fe_stereo.yaml", "feature_frontend: {calibration: camera_info}\n");
  write("est_stereo.yaml", "estimator: {filter: ekf}\n");
  write("est_mono.yaml", "estimator: {filter: ekf, pipeline: {observation: mono_pixel}}\n");
  write("est_other_topic.yaml", "estimator: {filter: ekf, features_topic: rt/dvslam/reference/features}\n");
  auto load = [&](const std::string& fe, const std::string& est) {
    try {
      Deployment::load(write_deployment(dir, "services:\n  - {name: fe, program: x, config: " + fe +
                                                 "}\n  - {name: est, program: y, config: " + est + "}\n"));
    } catch (const core::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  const std::string a = load("fe_mono.yaml", "est_stereo.yaml");
  EXPECT_NE(a.find("est_stereo.yaml: key 'estimator.pipeline.observation': stereo_point"), std::string::npos) << a;
  EXPECT_NE(a.find("feature_frontend.mono: true"), std::string::npos) << a;
  const std::string b = load("fe_stereo.yaml", "est_mono.yaml");
  EXPECT_NE(b.find("key 'estimator.pipeline.observation': mono_pixel"), std::string::npos) << b;
  EXPECT_EQ(load("fe_mono.yaml", "est_mono.yaml"), "");
  EXPECT_EQ(load("fe_stereo.yaml", "est_stereo.yaml"), "");
  EXPECT_EQ(load("fe_mono.yaml", "est_other_topic.yaml"), "");  // another topic: not this front-end's frames
}

namespace {
/// Sets (or, with nullptr, unsets) an environment variable for the lifetime of the object.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    value ? ::setenv(name, value, 1) : ::unsetenv(name);
  }
  ~ScopedEnv() { old_ ? ::setenv(name_, old_->c_str(), 1) : ::unsetenv(name_); }

 private:
  const char* name_;
  std::optional<std::string> old_;
};
}  // namespace

// The environment wins over the deployment file's transport (a container's DVSLAM_TRANSPORT_PROFILE
// over the profile of the file its launcher runs), and each replaced value is reported.
TEST(Launcher, TheEnvironmentWinsOverTheDeploymentFilesTransport) {
  const auto dir = test::scratch_dir("launcher6");
  const auto path = write_deployment(dir, "deployment: {name: t, transport: {profile: dvslam_wifi, domain_id: 3, peers: 10.0.0.9}}\n"
                                          "services:\n  - {name: a, program: " + kFake + "}\n");
  ScopedEnv profile("DVSLAM_TRANSPORT_PROFILE", "dvslam_local");
  ScopedEnv domain("DVSLAM_DOMAIN_ID", "42");
  ScopedEnv server("DVSLAM_DISCOVERY_SERVER", "127.0.0.1:11811");
  ScopedEnv peers("DVSLAM_PEERS", "");  // empty: not set
  ScopedEnv sec("DVSLAM_SECURITY_DIR", nullptr);
  Deployment d = Deployment::load(path);
  const auto changes = d.apply_environment();
  EXPECT_EQ(d.transport_profile, "dvslam_local");
  EXPECT_EQ(d.domain_id, 42);
  EXPECT_EQ(d.discovery_server, "127.0.0.1:11811");
  EXPECT_EQ(d.peers, "10.0.0.9");
  EXPECT_TRUE(d.security_dir.empty());
  ASSERT_EQ(changes.size(), 3u);
  EXPECT_EQ(changes[0], "transport.profile = dvslam_local from DVSLAM_TRANSPORT_PROFILE (the deployment file has dvslam_wifi)");
  EXPECT_EQ(changes[1], "transport.discovery_server = 127.0.0.1:11811 from DVSLAM_DISCOVERY_SERVER (the deployment file has none)");
  EXPECT_EQ(changes[2], "transport.domain_id = 42 from DVSLAM_DOMAIN_ID (the deployment file has 3)");
  // A value equal to the file's is no change; a domain that is not a number is refused.
  Deployment same = Deployment::load(path);
  ScopedEnv profile2("DVSLAM_TRANSPORT_PROFILE", "dvslam_wifi");
  ScopedEnv domain2("DVSLAM_DOMAIN_ID", "3");
  EXPECT_EQ(same.apply_environment().size(), 1u);  // the discovery server only
  ScopedEnv bad("DVSLAM_DOMAIN_ID", "three");
  Deployment refused = Deployment::load(path);
  try {
    refused.apply_environment();
    ADD_FAILURE() << "DVSLAM_DOMAIN_ID=three accepted";
  } catch (const core::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("DVSLAM_DOMAIN_ID"), std::string::npos) << e.what();
  }
}

// The launcher's children get the effective transport: the environment's where it was set.
TEST(Launcher, ChildrenRunTheEnvironmentsProfile) {
  const auto dir = test::scratch_dir("launcher7");
  const auto path = write_deployment(dir, "deployment: {name: t, stop_timeout_s: 5, transport: {profile: dvslam_wifi}}\nservices:\n"
                                          "  - {name: cam, program: " + kFake + ", role: source, env: {FAKE_MODE: env}}\n");
  ScopedEnv profile("DVSLAM_TRANSPORT_PROFILE", "dvslam_local");
  Deployment d = Deployment::load(path);
  d.apply_environment();
  std::ostringstream out;
  Supervisor::Options o;
  o.out = &out;
  o.log_dir = dir + "/logs";
  Supervisor s(d, o);
  s.start();
  for (int i = 0; i < 100 && !s.sources_done(); ++i) s.poll(50);
  EXPECT_TRUE(s.stop_all());
  EXPECT_NE(out.str().find("DVSLAM_TRANSPORT_PROFILE=dvslam_local"), std::string::npos) << out.str();
}
