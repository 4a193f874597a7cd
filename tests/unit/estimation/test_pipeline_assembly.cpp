// The one place that assembles a pipeline (estimation/pipeline_assembly.hpp, issue 19): the model of
// the observation kind, the checks of the frames against it, and monocular landmarks in the
// information filters (their anchor is a function of the pose: it was refused before).
#include <gtest/gtest.h>

#include <tuple>

#include "dvslam/core/se3.hpp"
#include "dvslam/estimation/eif.hpp"
#include "dvslam/estimation/inverse_depth_model.hpp"
#include "dvslam/estimation/pipeline_assembly.hpp"
#include "dvslam/estimation/seif.hpp"

using namespace dvslam;
using namespace dvslam::estimation;
using Kind = SlamPipelineOptions::ObservationKind;

namespace {

MonoCamera test_camera() {
  MonoCamera c;
  c.camera.width = 640;
  c.camera.height = 480;
  c.camera.fx = c.camera.fy = 450;
  c.camera.cx = 319.5;
  c.camera.cy = 239.5;
  c.T_B_C.linear() = core::R_B_C_forward();
  c.T_B_C.translation() = Eigen::Vector3d(0.1, 0.06, 0.5);
  return c;
}

core::FeatureFrame frame_of(const MonoCamera& c, double baseline) {
  core::FeatureFrame f;
  std::tie(f.image_width, f.image_height) = std::make_tuple(640u, 480u);
  std::tie(f.fx, f.fy, f.cx, f.cy, f.baseline) = std::make_tuple(c.camera.fx, c.camera.fy, c.camera.cx, c.camera.cy, baseline);
  f.T_B_C = c.T_B_C;
  return f;
}

Observation pixel(double u, double v) {
  Observation o;
  o.landmark_id = 5;
  o.z = Eigen::Vector2d(u, v);
  o.R = Eigen::Matrix2d::Identity();
  return o;
}

}  // namespace

TEST(PipelineAssembly, MonoPixelNeedsACameraAndGetsTheInverseDepthModel) {
  PipelineSpec spec;
  spec.pipeline.observation = Kind::kMonoPixel;
  const auto none = assemble_pipeline(spec);
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().kind, "config");
  EXPECT_NE(none.error().detail.find("mono_pixel needs the camera"), std::string::npos) << none.error().detail;
  spec.camera = test_camera();
  for (const std::string kind : {"ekf", "asvsf", "eif", "seif"}) {
    spec.filter = kind;
    const auto p = assemble_pipeline(spec);
    ASSERT_TRUE(p) << kind << ": " << p.error().detail;
    EXPECT_EQ((*p)->filter().model().name(), "inverse_depth_pixel") << kind;
  }
  spec.pipeline.observation = Kind::kStereoPoint;
  const auto st = assemble_pipeline(spec);
  ASSERT_TRUE(st);
  EXPECT_EQ((*st)->filter().model().name(), "stereo_point");
  spec.filter = "nope";
  const auto bad = assemble_pipeline(spec);
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().kind, "config");
}

TEST(PipelineAssembly, FramesOfTheOtherKindOrAnotherCameraAreRefusedNamingTheKey) {
  const MonoCamera c = test_camera();
  const auto mono = frame_of(c, 0.0), stereo = frame_of(c, 0.12);
  EXPECT_EQ(observation_kind_mismatch(Kind::kMonoPixel, mono), "");
  EXPECT_EQ(observation_kind_mismatch(Kind::kStereoPoint, stereo), "");
  const std::string a = observation_kind_mismatch(Kind::kStereoPoint, mono);
  EXPECT_NE(a.find("pipeline.observation is stereo_point"), std::string::npos) << a;
  const std::string b = observation_kind_mismatch(Kind::kMonoPixel, stereo);
  EXPECT_NE(b.find("feature_frontend.mono: true"), std::string::npos) << b;
  EXPECT_EQ(camera_mismatch(c, mono), "");
  auto other = mono;
  other.fx = 451;
  EXPECT_NE(camera_mismatch(c, other).find("intrinsics"), std::string::npos);
  other = mono;
  other.T_B_C.translation().z() += 0.01;
  EXPECT_EQ(camera_mismatch(c, other), "T_B_C");
  // What the estimator does with each frame: refuse it with a status counter, or use it.
  EXPECT_FALSE(refuse_frame(Kind::kMonoPixel, c, mono));
  const auto r1 = refuse_frame(Kind::kStereoPoint, std::nullopt, mono);
  ASSERT_TRUE(r1);
  EXPECT_EQ(r1->counter, "observation_kind");
  auto moved = mono;
  moved.cx += 1;
  const auto r2 = refuse_frame(Kind::kMonoPixel, c, moved);
  ASSERT_TRUE(r2);
  EXPECT_EQ(r2->counter, "camera_mismatch");
  const MonoCamera back = camera_of(mono);
  EXPECT_EQ(back.camera.fx, c.camera.fx);
  EXPECT_EQ(back.camera.width, c.camera.width);
}

TEST(PipelineAssembly, InformationFiltersTakeMonocularLandmarks) {
  // The anchor of an inverse-depth landmark is the camera centre, a function of the pose: the
  // augmentation's noise N has no variance there. Without the anchor variance both filters refused
  // every monocular landmark (and ran as dead reckoning).
  auto model = std::make_shared<InverseDepthModel>(test_camera().camera, test_camera().T_B_C);
  Seif seif(model);
  Eif eif(model);
  for (SlamFilter* f : {static_cast<SlamFilter*>(&seif), static_cast<SlamFilter*>(&eif)}) {
    f->initialize({1, 2, 0.3}, Eigen::Vector3d(1e-4, 1e-4, 1e-4).asDiagonal());
    const auto rep = f->update({pixel(300, 200)});
    EXPECT_EQ(rep.new_landmarks, 1u) << f->kind();
    ASSERT_EQ(f->num_landmarks(), 1u) << f->kind();
    // The landmark's anchor is the camera centre (to the 1 mm of the anchor variance), and its
    // XYZ point (landmark_xyz) lies on the pixel's ray at 1/ρ0.
    const auto l = f->landmark(5);
    ASSERT_TRUE(l);
    const core::Isometry3 T_W_C = model->T_W_C(f->pose());
    EXPECT_LT((l->mean.head<3>() - T_W_C.translation()).norm(), 1e-3) << f->kind();
    Eigen::Matrix3d P;
    const auto p = landmark_xyz(*l, &P);
    ASSERT_TRUE(p);
    const Eigen::Vector3d in_C = T_W_C.inverse() * *p;
    EXPECT_NEAR(in_C.x() / in_C.z() * 450 + 319.5, 300.0, 1e-4) << f->kind();
    EXPECT_NEAR(in_C.y() / in_C.z() * 450 + 239.5, 200.0, 1e-4) << f->kind();
    EXPECT_GT(P.trace(), 0.0);
  }
}

TEST(PipelineAssembly, TheInverseDepthConversionHookIsGivenOnlyToCovarianceFiltersWithTheInverseDepthModel) {
  PipelineSpec mono;
  mono.pipeline.observation = Kind::kMonoPixel;
  mono.camera = test_camera();
  auto ekf = assemble_filter(mono);
  ASSERT_TRUE(ekf);
  EXPECT_TRUE(linear_landmark_conversion(**ekf)) << "EKF + inverse depth: converts (§4.2)";
  mono.filter = "seif";
  auto seif = assemble_filter(mono);
  ASSERT_TRUE(seif);
  EXPECT_FALSE(linear_landmark_conversion(**seif)) << "an information filter keeps its inverse-depth landmarks";
  PipelineSpec stereo;
  auto s = assemble_filter(stereo);
  ASSERT_TRUE(s);
  EXPECT_FALSE(linear_landmark_conversion(**s)) << "stereo points: nothing to convert";
}
