// The other process of the two-process transport test: publishes the valid set of every wire type,
// then the invalid samples, over the loopback profile, and waits until its readers acknowledged.
#include <CLI/CLI.hpp>
#include <chrono>
#include <iostream>
#include <thread>

#include "dvslam/transport/pubsub.hpp"
#include "dvslam/transport/topics.hpp"
#include "transport_samples.hpp"

using namespace dvslam;
using namespace dvslam::transport;
namespace tp = dvslam::transport::topics;

template <class T>
using Raw = RawWriter<typename Wire<T>::Type, typename Wire<T>::PubSubType>;

int main(int argc, char** argv) {
  CLI::App app{"dvslam transport test peer: publishes every wire type"};
  int domain = 0, n = 5;
  unsigned seed = 1;
  std::string profile = "dvslam_loopback";
  app.add_option("--domain", domain, "DDS domain id")->required();
  app.add_option("--seed", seed, "sample seed");
  app.add_option("--count", n, "valid samples per type");
  app.add_option("--profile", profile, "participant profile");
  CLI11_PARSE(app, argc, argv);
  try {
    ParticipantOptions po;
    po.domain_id = domain;
    po.profile = profile;
    po.name = "transport_peer";
    Participant p(po);
    Raw<core::Image> img(p, tp::kLeftImage, tp::qos::kImage);
    Raw<core::CameraInfo> info(p, tp::kLeftCameraInfo, tp::qos::kCameraInfo);
    Raw<core::Odometry> odom(p, tp::kOdometry, tp::qos::kOdometry);
    Raw<core::PoseWithCovarianceStamped> pose(p, tp::estimator_pose("ekf"), tp::qos::kPose);
    Raw<core::FeatureFrame> feat(p, tp::kFeatures, tp::qos::kFeatures);
    Raw<core::LandmarkArray> map(p, tp::estimator_map("ekf"), tp::qos::kMap);
    Raw<core::PlaceMatch> place(p, tp::kPlaceMatch, tp::qos::kPlaceMatch);
    Raw<core::ServiceStatus> status(p, tp::kStatus, tp::qos::kStatus);
    Raw<core::EstimatorDiagnostics> diag(p, tp::estimator_diagnostics("ekf"), tp::qos::kDiagnostics);

    const auto timeout = std::chrono::seconds(20);
    bool matched = img.wait_for_readers(1, timeout) && info.wait_for_readers(1, timeout) && odom.wait_for_readers(1, timeout) &&
                   pose.wait_for_readers(1, timeout) && feat.wait_for_readers(1, timeout) && map.wait_for_readers(1, timeout) &&
                   place.wait_for_readers(1, timeout) && status.wait_for_readers(1, timeout) && diag.wait_for_readers(1, timeout);
    if (!matched) {
      std::cerr << "transport_peer: readers did not match within 20 s\n";
      return 2;
    }
    const auto set = test::make_valid_set(seed, n);
    for (int i = 0; i < n; ++i) {
      img.write(Wire<core::Image>::to_wire(set.images[i]));
      info.write(Wire<core::CameraInfo>::to_wire(set.camera_infos[i]));
      odom.write(Wire<core::Odometry>::to_wire(set.odometry[i]));
      pose.write(Wire<core::PoseWithCovarianceStamped>::to_wire(set.poses[i]));
      feat.write(Wire<core::FeatureFrame>::to_wire(set.features[i]));
      map.write(Wire<core::LandmarkArray>::to_wire(set.maps[i]));
      place.write(Wire<core::PlaceMatch>::to_wire(set.matches[i]));
      status.write(Wire<core::ServiceStatus>::to_wire(set.statuses[i]));
      diag.write(Wire<core::EstimatorDiagnostics>::to_wire(set.diagnostics[i]));
      std::this_thread::sleep_for(std::chrono::milliseconds(20));  // images are best effort: pace them
    }
    // Invalid samples, in the order of test::expected_rejections().
    {
      auto w = Wire<core::Image>::to_wire(set.images.back());
      w.header().stamp().sec(w.header().stamp().sec() + 1);
      w.data().resize(w.data().size() / 2);
      img.write(w);
    }
    {
      auto w = Wire<core::Odometry>::to_wire(set.odometry.back());
      w.header().stamp().sec(w.header().stamp().sec() + 1);
      w.twist().twist().linear().x(std::nan(""));
      odom.write(w);
      auto old = Wire<core::Odometry>::to_wire(set.odometry.front());  // older than the last valid one
      odom.write(old);
    }
    {
      auto w = Wire<core::FeatureFrame>::to_wire(set.features.back());
      w.header().stamp().sec(w.header().stamp().sec() + 1);
      w.features()[0].v(1.0e6f);
      feat.write(w);
      feat.write(Wire<core::FeatureFrame>::to_wire(set.features.back()));  // duplicate stamp
    }
    {
      auto w = Wire<core::PoseWithCovarianceStamped>::to_wire(set.poses.back());
      w.header().stamp().sec(w.header().stamp().sec() + 1);
      w.pose().pose().orientation().w(5.0);
      pose.write(w);
    }
    {
      auto w = Wire<core::CameraInfo>::to_wire(set.camera_infos.back());
      w.k()[4] = -3.0;
      info.write(w);
    }
    {
      auto w = Wire<core::LandmarkArray>::to_wire(set.maps.back());
      w.header().stamp().sec(w.header().stamp().sec() + 1);
      w.landmarks()[0].position().x(std::numeric_limits<double>::infinity());
      map.write(w);
    }
    {
      auto w = Wire<core::PlaceMatch>::to_wire(set.matches.back());
      w.header().stamp().sec(w.header().stamp().sec() + 1);
      w.score(std::nan(""));
      place.write(w);
    }
    {
      auto w = Wire<core::ServiceStatus>::to_wire(set.statuses.back());
      w.state(200);
      status.write(w);
    }
    {
      auto w = Wire<core::EstimatorDiagnostics>::to_wire(set.diagnostics.back());
      w.header().stamp().sec(w.header().stamp().sec() + 1);
      w.nis(std::nan(""));
      diag.write(w);
    }
    // Wait until every reliable reader acknowledged, then linger briefly for the best-effort images.
    eprosima::fastrtps::Duration_t ack(10, 0);
    odom.dds()->wait_for_acknowledgments(ack);
    feat.dds()->wait_for_acknowledgments(ack);
    pose.dds()->wait_for_acknowledgments(ack);
    map.dds()->wait_for_acknowledgments(ack);
    place.dds()->wait_for_acknowledgments(ack);
    status.dds()->wait_for_acknowledgments(ack);
    diag.dds()->wait_for_acknowledgments(ack);
    info.dds()->wait_for_acknowledgments(ack);
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
  } catch (const std::exception& e) {
    std::cerr << "transport_peer: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
