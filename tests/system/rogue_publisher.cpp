// rogue_publisher: a participant on the pipeline's domain that sends malformed samples on every topic
// of the pipeline, written straight as DDS types (bypassing our own validation): NaN and infinite
// numbers, sizes that contradict the header, oversized sequences, invalid times, and ancient,
// duplicate and out-of-order stamps. Used by test_rogue_publisher.sh; prints how many it sent.
#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <iostream>
#include <limits>
#include <thread>

#include "dvslam/core/messages.hpp"
#include "dvslam/transport/pubsub.hpp"
#include "dvslam/transport/topics.hpp"
#include "dvslam/transport/wire.hpp"

using namespace dvslam;
namespace tp = transport::topics;

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

template <class T>
using Raw = transport::RawWriter<typename transport::Wire<T>::Type, typename transport::Wire<T>::PubSubType>;

core::Header ancient(core::TimeNs t) { return core::Header{t, "rogue"}; }

core::Image valid_image(core::TimeNs t) {
  core::Image i;
  i.header = ancient(t);
  i.width = 640;
  i.height = 480;
  i.step = 640;
  i.data.assign(640 * 480, 7);
  return i;
}

core::FeatureFrame valid_frame(core::TimeNs t, std::size_t n) {
  core::FeatureFrame f;
  f.header = ancient(t);
  f.camera_id = "rogue";
  f.image_width = 640;
  f.image_height = 480;
  f.fx = f.fy = 400;
  f.cx = 320;
  f.cy = 240;
  f.baseline = 0.12;
  for (std::size_t i = 0; i < n; ++i) {
    core::Feature x;
    x.u = 10;
    x.v = 10;
    x.has_point = true;
    x.point_B = Eigen::Vector3d(2, 0, 0.5);
    x.cov_B = Eigen::Matrix3d::Identity() * 1e-4;
    x.track_id = 1000 + i;
    x.track_length = 50;
    f.features.push_back(x);
  }
  return f;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"rogue_publisher: malformed samples on every dvslam topic (fault test)"};
  double duration_s = 20, period_s = 0.2;
  std::string profile = "dvslam_local";
  app.add_option("--duration", duration_s, "seconds to keep sending")->capture_default_str();
  app.add_option("--period", period_s, "seconds between rounds (one sample of every kind per round)")
      ->capture_default_str();
  app.add_option("--profile", profile, "participant profile")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  try {
    transport::ParticipantOptions po;
    po.name = "rogue";
    po.profile = profile;
    transport::Participant p(po);
    Raw<core::Odometry> odom(p, tp::kOdometry, tp::qos::kOdometry);
    Raw<core::Image> left(p, tp::kLeftImage, tp::qos::kImage), right(p, tp::kRightImage, tp::qos::kImage);
    Raw<core::CameraInfo> info_l(p, tp::kLeftCameraInfo, tp::qos::kCameraInfo),
        info_r(p, tp::kRightCameraInfo, tp::qos::kCameraInfo);
    Raw<core::FeatureFrame> feats(p, tp::kFeatures, tp::qos::kFeatures);
    Raw<core::PlaceMatch> place(p, tp::kPlaceMatch, tp::qos::kPlaceMatch);
    Raw<core::PoseWithCovarianceStamped> gt(p, tp::kGroundTruth, tp::qos::kGroundTruth);
    Raw<core::ServiceStatus> status(p, tp::kStatus, tp::qos::kStatus);
    std::this_thread::sleep_for(std::chrono::seconds(2));  // discovery

    using W = transport::Wire<core::Odometry>;
    std::uint64_t sent = 0;
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(duration_s);
    int round = 0;
    while (std::chrono::steady_clock::now() < end) {
      ++round;
      // --- odometry: NaN pose, infinite twist, NaN covariance, invalid time, and ancient stamps that go
      // backwards and repeat (the first of those is well-formed: it must be refused as out of order).
      core::Odometry o;
      o.header = ancient(1'000'000);
      auto w = W::to_wire(o);
      auto bad = w;
      bad.pose().pose().position().x(kNaN);
      sent += odom.write(bad);
      bad = w;
      bad.twist().twist().linear().x(kInf);
      sent += odom.write(bad);
      bad = w;
      bad.pose().covariance()[0] = kNaN;
      sent += odom.write(bad);
      bad = w;
      bad.header().stamp().nanosec(2'000'000'000u);
      sent += odom.write(bad);
      bad = w;
      bad.header().stamp().nanosec(static_cast<std::uint32_t>(1'000'000 - round % 1000));  // backwards every round
      sent += odom.write(bad);
      sent += odom.write(bad);  // duplicate
      // --- images: data size against the header, empty, unknown encoding, step < width, oversized.
      auto img = transport::Wire<core::Image>::to_wire(valid_image(1'000'000));
      auto bi = img;
      bi.data().resize(1000);
      sent += left.write(bi);
      sent += right.write(bi);
      bi = img;
      bi.width(0);
      sent += left.write(bi);
      bi = img;
      bi.encoding("bogus");
      sent += right.write(bi);
      bi = img;
      bi.step(10);
      sent += left.write(bi);
      bi = img;
      bi.width(100000);
      bi.height(100000);
      sent += right.write(bi);
      // --- camera info: NaN intrinsics, negative focal length.
      core::CameraInfo ci;
      ci.header = ancient(1'000'000);
      ci.width = 640;
      ci.height = 480;
      ci.k = {400, 0, 320, 0, 400, 240, 0, 0, 1};
      auto wi = transport::Wire<core::CameraInfo>::to_wire(ci);
      auto bci = wi;
      bci.k()[0] = kNaN;
      sent += info_l.write(bci);
      bci = wi;
      bci.k()[4] = -400;
      sent += info_r.write(bci);
      // --- features: NaN point, NaN descriptor, point outside the image, bad laplacian, bad intrinsics,
      // more features than the limit, and a well-formed frame with an ancient stamp (out of order).
      auto wf = transport::Wire<core::FeatureFrame>::to_wire(valid_frame(1'000'000, 5));
      auto bf = wf;
      bf.features()[0].point()[0] = std::numeric_limits<float>::quiet_NaN();
      sent += feats.write(bf);
      bf = wf;
      bf.features()[1].descriptor()[3] = 0x7e00;  // half-precision NaN
      sent += feats.write(bf);
      bf = wf;
      bf.features()[2].u(5000);
      sent += feats.write(bf);
      bf = wf;
      bf.features()[3].laplacian(3);
      sent += feats.write(bf);
      bf = wf;
      bf.fx(-1);
      sent += feats.write(bf);
      bf = wf;
      bf.features()[4].covariance()[0] = -1;  // not a covariance
      sent += feats.write(bf);
      if (round % 10 == 1) {
        auto huge = transport::Wire<core::FeatureFrame>::to_wire(valid_frame(1'000'000, 20001));
        sent += feats.write(huge);
      }
      bf = wf;
      bf.header().stamp().nanosec(static_cast<std::uint32_t>(1'000'000 - round % 1000));
      sent += feats.write(bf);
      // --- place match: NaN score / points.
      core::PlaceMatch pm;
      pm.header = ancient(1'000'000);
      core::Correspondence c;
      c.track_id = 5;
      c.landmark_id = 6;
      pm.correspondences.push_back(c);
      auto wp = transport::Wire<core::PlaceMatch>::to_wire(pm);
      auto bp = wp;
      bp.score(kNaN);
      sent += place.write(bp);
      bp = wp;
      bp.correspondences()[0].query_point().y(kInf);
      sent += place.write(bp);
      // --- ground truth and status: NaN.
      core::PoseWithCovarianceStamped g;
      g.header = ancient(1'000'000);
      auto wg = transport::Wire<core::PoseWithCovarianceStamped>::to_wire(g);
      wg.pose().pose().orientation().w(kNaN);
      sent += gt.write(wg);
      core::ServiceStatus st;
      st.service = "rogue";
      auto ws = transport::Wire<core::ServiceStatus>::to_wire(st);
      ws.rate_in_hz(kNaN);
      sent += status.write(ws);
      std::this_thread::sleep_for(std::chrono::duration<double>(period_s));
    }
    std::cout << "rogue_publisher: " << round << " rounds, " << sent << " malformed samples written\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "rogue_publisher: " << e.what() << "\n";
    return 2;
  }
}
