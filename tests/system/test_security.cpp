// DDS Security (deploy/security/make_security.sh + Fast DDS builtin plugins), between processes:
//  - certified participants with the right permissions exchange odometry;
//  - a participant without a certificate sees and injects nothing;
//  - a certified participant without permission to publish odometry cannot make the estimator
//    consume its samples (locally refused; with a permissions file taken from another identity it is
//    refused at authentication);
//  - a packet capture on the link holds no readable payload (the same capture of a plain run does).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <future>
#include <sstream>
#include <thread>

#include "test_support.hpp"

namespace fs = std::filesystem;

namespace {

struct Run {
  std::string out;
  int rc{0};
};

Run run(const std::string& cmd) {
  Run r;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return {"popen failed", -1};
  char buf[4096];
  while (std::fgets(buf, sizeof(buf), p)) r.out += buf;
  const int st = pclose(p);
  r.rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

std::future<Run> run_async(const std::string& cmd) {
  return std::async(std::launch::async, [cmd] { return run(cmd); });
}

class Security : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = dvslam::test::scratch_dir("security");
    const auto r = run(dvslam::test::source_dir() + "/deploy/security/make_security.sh " + dir_);
    ASSERT_EQ(r.rc, 0) << r.out;
  }
  static std::string peer(int domain, const std::string& identity, const std::string& args, const std::string& sec_dir = dir_) {
    std::string cmd = dvslam::test::binary_dir() + "/tests/secure_peer --domain " + std::to_string(domain) + " " + args;
    if (!identity.empty()) cmd += " --security-dir " + sec_dir + " --identity " + identity;
    return cmd;
  }
  static int domain(int) { return dvslam::test::unique_domain(); }
  static std::string dir_;
};
std::string Security::dir_;

TEST_F(Security, CertifiedParticipantsExchange) {
  const int d = domain(1);
  // dvslam_local has shared memory + UDP; secure participants drop the shared memory (Fast DDS 2.9
  // handshakes stall over it) and still exchange, authenticated, over UDP.
  auto listener = run_async(peer(d, "estimator", "--listen-odom 6 --profile dvslam_local"));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const auto pub = run(peer(d, "odometry_bridge", "--publish-odom 10 --profile dvslam_local"));
  const auto lis = listener.get();
  EXPECT_NE(pub.out.find("matched 1"), std::string::npos) << pub.out;
  EXPECT_NE(lis.out.find("received 10 marked 10"), std::string::npos) << lis.out;
  EXPECT_NE(pub.out.find("transports udp 1 shm 0 builtin 0"), std::string::npos) << pub.out;
  EXPECT_NE(lis.out.find("transports udp 1 shm 0 builtin 0"), std::string::npos) << lis.out;
  EXPECT_NE(pub.out.find("unauthenticated 0"), std::string::npos) << pub.out;
  std::cout << "[security] certified exchange: " << lis.out;
}

TEST_F(Security, ParticipantWithoutCertificateSeesAndInjectsNothing) {
  const int d = domain(2);
  // It cannot read...
  auto plain_listener = run_async(peer(d, "", "--listen-odom 5"));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const auto pub = run(peer(d, "odometry_bridge", "--publish-odom 10 --wait-match 3"));
  const auto pl = plain_listener.get();
  EXPECT_NE(pl.out.find("received 0 marked 0"), std::string::npos) << pl.out;
  EXPECT_NE(pub.out.find("matched 0"), std::string::npos) << pub.out;
  // ...nor inject.
  auto estimator = run_async(peer(d, "estimator", "--listen-odom 5"));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const auto injector = run(peer(d, "", "--publish-odom 10 --wait-match 3"));
  const auto est = estimator.get();
  EXPECT_NE(injector.out.find("matched 0"), std::string::npos) << injector.out;
  EXPECT_NE(est.out.find("received 0 marked 0"), std::string::npos) << est.out;
}

TEST_F(Security, CertifiedParticipantWithoutPermissionCannotFeedTheEstimator) {
  const int d = domain(3);
  auto estimator = run_async(peer(d, "estimator", "--listen-odom 6"));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  // 1. Its own (valid, signed) permissions do not allow publishing odometry: the writer is refused.
  const auto observer = run(peer(d, "observer", "--publish-odom 10 --wait-match 2"));
  EXPECT_EQ(observer.rc, 10) << observer.out;
  EXPECT_NE(observer.out.find("writer refused"), std::string::npos) << observer.out;
  // 2. Presenting the odometry bridge's permissions with its own certificate: subject mismatch, refused.
  const std::string stolen = dvslam::test::scratch_dir("security-stolen");
  for (const auto& e : fs::directory_iterator(dir_)) fs::copy(e.path(), stolen + "/" + e.path().filename().string());
  fs::copy_file(stolen + "/odometry_bridge_permissions.p7s", stolen + "/observer_permissions.p7s", fs::copy_options::overwrite_existing);
  const auto thief = run(peer(d, "observer", "--publish-odom 10 --wait-match 2", stolen));
  EXPECT_NE(thief.rc, 0) << thief.out;
  const auto est = estimator.get();
  EXPECT_NE(est.out.find("received 0 marked 0"), std::string::npos) << est.out;
  std::cout << "[security] observer: rc " << observer.rc << "; observer with stolen permissions: rc " << thief.rc
            << "; estimator: " << est.out;
}

TEST_F(Security, CaptureOnTheLinkHoldsNoReadablePayload) {
  if (::geteuid() != 0) GTEST_FAIL() << "needs root for tcpdump on lo (CI runs as root)";
  const std::string marker = "DVSLAM-SECRET-" + std::to_string(::getpid());
  auto capture_run = [&](bool secure, int d) {
    const std::string pcap = dvslam::test::scratch_dir("security-pcap") + "/cap.pcap";
    auto tcpdump = run_async("timeout 8 tcpdump -i lo -U -w " + pcap + " udp");
    std::this_thread::sleep_for(std::chrono::milliseconds(800));
    auto listener = run_async(peer(d, secure ? "estimator" : "", "--listen-odom 4 --marker " + marker));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    const auto pub = run(peer(d, secure ? "odometry_bridge" : "", "--publish-odom 10 --marker " + marker));
    const auto lis = listener.get();
    tcpdump.get();
    std::ifstream in(pcap, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), {});
    std::size_t hits = 0;
    for (auto pos = bytes.find(marker); pos != std::string::npos; pos = bytes.find(marker, pos + 1)) ++hits;
    return std::make_tuple(lis.out, bytes.size(), hits);
  };
  const auto [plain_out, plain_bytes, plain_hits] = capture_run(false, domain(4));
  const auto [secure_out, secure_bytes, secure_hits] = capture_run(true, domain(5));
  // Control: in a plain run the marker is on the wire and delivered.
  EXPECT_NE(plain_out.find("received 10 marked 10"), std::string::npos) << plain_out;
  EXPECT_GE(plain_hits, 10u);
  // Secure run: delivered to the certified reader, but never readable on the wire.
  EXPECT_NE(secure_out.find("received 10 marked 10"), std::string::npos) << secure_out;
  EXPECT_GT(secure_bytes, 1000u);
  EXPECT_EQ(secure_hits, 0u);
  std::cout << "[security] capture: plain run " << plain_bytes << " bytes, marker seen " << plain_hits << " times; secure run "
            << secure_bytes << " bytes, marker seen " << secure_hits << " times\n";
}

}  // namespace
