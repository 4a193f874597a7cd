// Conversions core ⇄ wire round-trip for every type (through CDR serialization too), and the
// validation boundary rejects each kind of bad input with the right error kind.
#include <gtest/gtest.h>

#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>
#include <fastrtps/rtps/common/SerializedPayload.h>

#include <limits>

#include "dvslam/transport/wire.hpp"
#include "sample_messages.hpp"

using namespace dvslam;
using transport::Wire;

namespace {

// core → wire → CDR bytes → wire → core.
template <class T>
T through_the_wire(const T& m) {
  typename Wire<T>::Type w = Wire<T>::to_wire(m);
  typename Wire<T>::PubSubType type;
  eprosima::fastrtps::rtps::SerializedPayload_t payload(type.getSerializedSizeProvider(&w)());
  EXPECT_TRUE(type.serialize(&w, &payload));
  typename Wire<T>::Type back;
  EXPECT_TRUE(type.deserialize(&payload, &back));
  auto r = Wire<T>::from_wire(back);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error().kind + ": " + r.error().detail);
  return r.ok() ? r.value() : T{};
}

template <class T>
std::string reject_kind(const typename Wire<T>::Type& w, const transport::Limits& lim = {}) {
  auto r = Wire<T>::from_wire(w, lim);
  return r.ok() ? "accepted" : r.error().kind;
}

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

}  // namespace

TEST(WireRoundTrip, EveryTypeFieldByField) {
  test::SampleFactory f(42);
  const auto exact = [](const auto& m) { EXPECT_EQ(test::diff(m, through_the_wire(m)), ""); };
  for (int i = 0; i < 5; ++i) {
    exact(f.image());
    exact(f.camera_info());
    exact(f.odometry());
    exact(f.pose());
    // The compact feature encoding rounds (next test) and is then exact: it is idempotent.
    exact(transport::wire_rounded(f.feature_frame()));
    exact(f.landmarks());
    exact(f.place_match());
    exact(f.status());
    exact(f.diagnostics());
  }
}

TEST(WireRoundTrip, CompactFeaturesKeepTheirPrecisionAndAreSmall) {
  // Full-precision features through the compact encoding: descriptors to half precision, points,
  // rays and covariances to float, the covariance symmetric; and a feature costs ≤ 220 bytes on the
  // wire (it was ~430 with float descriptors and double geometry).
  test::SampleFactory f(7);
  const auto m = f.feature_frame(200);
  const auto back = through_the_wire(m);
  ASSERT_EQ(back.features.size(), m.features.size());
  double worst_desc = 0, worst_point = 0, worst_cov = 0;
  for (std::size_t i = 0; i < m.features.size(); ++i) {
    const auto& a = m.features[i];
    const auto& b = back.features[i];
    for (std::size_t k = 0; k < a.descriptor.size(); ++k)
      worst_desc = std::max(worst_desc, std::abs(static_cast<double>(a.descriptor[k]) - b.descriptor[k]) /
                                            std::max(1e-3, std::abs(static_cast<double>(a.descriptor[k]))));
    EXPECT_EQ(a.has_point, b.has_point);
    EXPECT_EQ(a.track_id, b.track_id);
    EXPECT_EQ(a.track_length, b.track_length);
    EXPECT_EQ(a.dynamic, b.dynamic);
    EXPECT_EQ(a.u, b.u);
    worst_point =
        std::max({worst_point, (a.point_B - b.point_B).norm() / a.point_B.norm(), (a.ray_B - b.ray_B).norm()});
    if (a.has_point) {
      worst_cov = std::max(worst_cov, (a.cov_B - b.cov_B).norm() / a.cov_B.norm());
      EXPECT_EQ((b.cov_B - b.cov_B.transpose()).norm(), 0.0);
    }
  }
  EXPECT_LE(worst_desc, std::ldexp(1.0, -11));  // half: 11 significant bits, round to nearest
  EXPECT_GT(worst_desc, 0.0);                   // it is rounded (the test data is not half-exact)
  EXPECT_LE(worst_point, 1e-6);
  EXPECT_LE(worst_cov, 1e-6);
  typename Wire<core::FeatureFrame>::Type w = Wire<core::FeatureFrame>::to_wire(m);
  typename Wire<core::FeatureFrame>::PubSubType type;
  auto empty = m;
  empty.features.clear();
  auto we = Wire<core::FeatureFrame>::to_wire(empty);
  const double per_feature =
      static_cast<double>(type.getSerializedSizeProvider(&w)() - type.getSerializedSizeProvider(&we)()) /
      static_cast<double>(m.features.size());
  EXPECT_LE(per_feature, 220.0);
  EXPECT_GE(per_feature, 180.0);
}

TEST(WireRoundTrip, DiffDetectsChanges) {
  // The comparator itself must see a change in a deep field, or the round-trip test proves nothing.
  test::SampleFactory f(1);
  auto a = f.feature_frame();
  auto b = a;
  b.features[3].descriptor[17] += 1e-3f;
  EXPECT_EQ(test::diff(a, b), "features[3].descriptor");
  auto o = f.odometry();
  auto p = o;
  p.twist_covariance(4, 5) += 1e-6;
  EXPECT_EQ(test::diff(o, p), "twist.covariance");
}

TEST(WireTime, SplitsNanoseconds) {
  const core::TimeNs t = 1'234'567'890'123'456'789LL;
  auto w = transport::to_wire_time(t);
  EXPECT_EQ(w.sec(), 1'234'567'890);
  EXPECT_EQ(w.nanosec(), 123'456'789u);
  EXPECT_EQ(*transport::from_wire_time(w), t);
  w.nanosec(1'000'000'000u);
  EXPECT_EQ(transport::from_wire_time(w).error().kind, "bad_stamp");
  w.nanosec(0);
  w.sec(-5);
  EXPECT_EQ(transport::from_wire_time(w).error().kind, "bad_stamp");
}

TEST(WireValidation, Image) {
  test::SampleFactory f(3);
  auto good = Wire<core::Image>::to_wire(f.image());
  EXPECT_EQ(reject_kind<core::Image>(good), "accepted");
  auto w = good;
  w.data().pop_back();
  EXPECT_EQ(reject_kind<core::Image>(w), "size_mismatch");
  w = good;
  w.step(w.width() - 1);
  EXPECT_EQ(reject_kind<core::Image>(w), "size_mismatch");
  w = good;
  w.encoding("yuv422_weird");
  EXPECT_EQ(reject_kind<core::Image>(w), "bad_encoding");
  w = good;
  w.width(0);
  EXPECT_EQ(reject_kind<core::Image>(w), "size_mismatch");
  transport::Limits small;
  small.max_image_side = 16;
  EXPECT_EQ(reject_kind<core::Image>(good, small), "too_large");
}

TEST(WireValidation, OdometryAndPose) {
  test::SampleFactory f(4);
  auto good = Wire<core::Odometry>::to_wire(f.odometry());
  EXPECT_EQ(reject_kind<core::Odometry>(good), "accepted");
  auto w = good;
  w.pose().pose().position().x(kNaN);
  EXPECT_EQ(reject_kind<core::Odometry>(w), "nan");
  w = good;
  w.twist().twist().angular().z(std::numeric_limits<double>::infinity());
  EXPECT_EQ(reject_kind<core::Odometry>(w), "nan");
  w = good;
  w.pose().pose().orientation().w(0);
  w.pose().pose().orientation().x(0);
  w.pose().pose().orientation().y(0);
  w.pose().pose().orientation().z(0);
  EXPECT_EQ(reject_kind<core::Odometry>(w), "bad_value");
  w = good;
  w.pose().covariance()[7] = -1.0;  // (1,1) variance
  EXPECT_EQ(reject_kind<core::Odometry>(w), "bad_value");
  w = good;
  w.twist().covariance()[3] = kNaN;
  EXPECT_EQ(reject_kind<core::Odometry>(w), "nan");
  auto p = Wire<core::PoseWithCovarianceStamped>::to_wire(f.pose());
  p.pose().covariance()[0] = kNaN;
  EXPECT_EQ(reject_kind<core::PoseWithCovarianceStamped>(p), "nan");
}

TEST(WireValidation, FeatureFrame) {
  test::SampleFactory f(5);
  auto good = Wire<core::FeatureFrame>::to_wire(f.feature_frame());
  EXPECT_EQ(reject_kind<core::FeatureFrame>(good), "accepted");
  auto w = good;
  w.features()[2].u(2000.0f);
  EXPECT_EQ(reject_kind<core::FeatureFrame>(w), "out_of_bounds");
  w = good;
  w.features()[4].descriptor()[5] = 0x7e00;  // half-precision NaN
  EXPECT_EQ(reject_kind<core::FeatureFrame>(w), "nan");
  w = good;
  w.features()[4].descriptor()[9] = 0xfc00;  // half-precision -inf
  EXPECT_EQ(reject_kind<core::FeatureFrame>(w), "nan");
  w = good;
  w.features()[1].laplacian(0);
  EXPECT_EQ(reject_kind<core::FeatureFrame>(w), "bad_value");
  w = good;
  w.features()[1].has_point(true);
  w.features()[1].point()[2] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(reject_kind<core::FeatureFrame>(w), "nan");
  w = good;
  w.features()[1].has_point(true);
  w.features()[1].covariance()[3] = -1.0f;  // yy
  EXPECT_EQ(reject_kind<core::FeatureFrame>(w), "bad_value");
  w = good;
  w.features()[3].ray()[0] = std::numeric_limits<float>::infinity();
  EXPECT_EQ(reject_kind<core::FeatureFrame>(w), "nan");
  w = good;
  w.fx(-1.0);
  EXPECT_EQ(reject_kind<core::FeatureFrame>(w), "bad_value");
  transport::Limits lim;
  lim.max_features = 10;
  EXPECT_EQ(reject_kind<core::FeatureFrame>(good, lim), "too_large");
}

TEST(WireValidation, OtherTypes) {
  test::SampleFactory f(6);
  auto ci = Wire<core::CameraInfo>::to_wire(f.camera_info());
  ci.k()[0] = 0;
  EXPECT_EQ(reject_kind<core::CameraInfo>(ci), "bad_value");
  ci = Wire<core::CameraInfo>::to_wire(f.camera_info());
  ci.d().push_back(0.1);  // plumb_bob takes 5
  EXPECT_EQ(reject_kind<core::CameraInfo>(ci), "size_mismatch");
  auto la = Wire<core::LandmarkArray>::to_wire(f.landmarks());
  la.landmarks()[3].covariance()[4] = kNaN;
  EXPECT_EQ(reject_kind<core::LandmarkArray>(la), "nan");
  auto pm = Wire<core::PlaceMatch>::to_wire(f.place_match());
  pm.correspondences()[0].old_point().y(kNaN);
  EXPECT_EQ(reject_kind<core::PlaceMatch>(pm), "nan");
  auto st = Wire<core::ServiceStatus>::to_wire(f.status());
  st.state(9);
  EXPECT_EQ(reject_kind<core::ServiceStatus>(st), "bad_value");
  auto dg = Wire<core::EstimatorDiagnostics>::to_wire(f.diagnostics());
  dg.psi_diagonal()[2] = kNaN;
  EXPECT_EQ(reject_kind<core::EstimatorDiagnostics>(dg), "nan");
}
