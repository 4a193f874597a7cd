#include <gtest/gtest.h>

#include "dvslam/core/camera.hpp"

using namespace dvslam::core;

TEST(PinholeCamera, ProjectUnprojectRoundTripWithDistortion) {
  PinholeCamera cam;
  cam.width = 752;
  cam.height = 480;
  cam.fx = 458.654;
  cam.fy = 457.296;
  cam.cx = 367.215;
  cam.cy = 248.375;
  cam.distortion = {-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05, 0.0};  // EuRoC cam0
  for (double u = 20; u < 740; u += 90) {
    for (double v = 20; v < 470; v += 70) {
      const Eigen::Vector3d ray = cam.unproject({u, v});
      EXPECT_NEAR(ray.norm(), 1.0, 1e-12);
      const auto uv = cam.project(ray * 3.0);
      ASSERT_TRUE(uv.has_value());
      EXPECT_NEAR(uv->x(), u, 1e-6);
      EXPECT_NEAR(uv->y(), v, 1e-6);
    }
  }
  EXPECT_FALSE(cam.project({0.0, 0.0, -1.0}).has_value());
}

TEST(StereoRig, TriangulateInvertsProjection) {
  StereoRig rig;
  rig.left.fx = rig.left.fy = 450.0;
  rig.baseline = 0.12;
  const Eigen::Vector3d p(0.4, -0.3, 5.0);
  const auto s = rig.project_stereo(p);
  ASSERT_TRUE(s.has_value());
  const double d = s->x() - s->z();
  EXPECT_NEAR(d, 450.0 * 0.12 / 5.0, 1e-12);  // d = f b / Z
  const auto q = rig.triangulate(s->x(), s->y(), d);
  ASSERT_TRUE(q.has_value());
  EXPECT_TRUE(q->isApprox(p, 1e-12));
  EXPECT_FALSE(rig.triangulate(100, 100, 0.0).has_value());
  EXPECT_FALSE(rig.triangulate(100, 100, -1.0).has_value());
}

TEST(PinholeCamera, ValidateRejectsBadParameters) {
  PinholeCamera cam;
  EXPECT_NO_THROW(cam.validate());
  cam.fx = 0;
  EXPECT_THROW(cam.validate(), std::invalid_argument);
  cam.fx = 500;
  cam.width = -1;
  EXPECT_THROW(cam.validate(), std::invalid_argument);
  cam.width = 640;
  cam.cx = std::nan("");
  EXPECT_THROW(cam.validate(), std::invalid_argument);
}
