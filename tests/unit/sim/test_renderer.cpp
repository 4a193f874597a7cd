// Geometry of the renderer (issue #5 acceptance): depth and surface maps equal an independent ray
// cast; image content lands where the ground-truth pose projects it (a dot target's centroid); the
// disparity of rendered pairs matches f·b/Z; moving-object pixels are labelled.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include <opencv2/imgproc.hpp>

#include "dvslam/core/stats.hpp"
#include "dvslam/sim/renderer.hpp"

using namespace dvslam;

namespace {

std::shared_ptr<const sim::World> office() {
  static const auto w = sim::World::load("office_loop");
  return w;
}

/// A room with dot targets on the north and east walls (plain walls around them).
const char* kDots = R"(name: dots
seed: 2
height: 2.5
boundary: [[0, 0], [10, 0], [10, 14], [0, 14]]
posters:
  spacing: 0
  list:
    - {at: [5, 14], width: 0.5, height: 0.5, bottom: 0.3, style: dot, dot_radius: 0.05}
    - {at: [10, 7], width: 0.5, height: 0.5, bottom: 0.6, style: dot, dot_radius: 0.04}
textures:
  wall: {texels_per_metre: 160}
moving_objects: {enabled: false}
trajectory:
  corners: [[1.5, 1.5], [8.5, 1.5], [8.5, 12.5], [1.5, 12.5]]
  corner_radius: 1.0
  laps: 1
)";

std::shared_ptr<const sim::World> dots() {
  static const auto w = sim::World::from_yaml(kDots, "dots.yaml");
  return w;
}

/// Centroid of a dark blob on a light background around a predicted position.
std::optional<Eigen::Vector2d> dark_centroid(const cv::Mat& img, const Eigen::Vector2d& guess, int half) {
  const int x0 = static_cast<int>(std::lround(guess.x())) - half, y0 = static_cast<int>(std::lround(guess.y())) - half;
  if (x0 < 0 || y0 < 0 || x0 + 2 * half >= img.cols || y0 + 2 * half >= img.rows) return std::nullopt;
  std::vector<double> border;
  for (int k = 0; k <= 2 * half; ++k) {
    border.push_back(img.at<std::uint8_t>(y0, x0 + k));
    border.push_back(img.at<std::uint8_t>(y0 + 2 * half, x0 + k));
    border.push_back(img.at<std::uint8_t>(y0 + k, x0));
    border.push_back(img.at<std::uint8_t>(y0 + k, x0 + 2 * half));
  }
  const double bg = core::median(border);
  double sw = 0, sx = 0, sy = 0;
  for (int y = y0; y <= y0 + 2 * half; ++y)
    for (int x = x0; x <= x0 + 2 * half; ++x) {
      const double w = std::max(0.0, bg - img.at<std::uint8_t>(y, x));
      sw += w;
      sx += w * x;
      sy += w * y;
    }
  if (sw <= 0) return std::nullopt;
  return Eigen::Vector2d(sx / sw, sy / sw);
}

/// The ideal image of a dark disk on a plane: the coverage-weighted centroid of the pixels whose
/// viewing rays (4×4 per pixel) hit the disk. Independent of the renderer (analytic ray casting).
Eigen::Vector2d ideal_centroid(const core::PinholeCamera& cam, const core::Isometry3& T_W_C, const Eigen::Vector3d& centre,
                               const Eigen::Vector3d& normal, double radius, const Eigen::Vector2d& guess, int half) {
  const Eigen::Vector3d o = T_W_C.translation();
  double sw = 0, sx = 0, sy = 0;
  for (int y = static_cast<int>(std::lround(guess.y())) - half; y <= static_cast<int>(std::lround(guess.y())) + half; ++y)
    for (int x = static_cast<int>(std::lround(guess.x())) - half; x <= static_cast<int>(std::lround(guess.x())) + half; ++x) {
      int inside = 0;
      for (int j = 0; j < 4; ++j)
        for (int i = 0; i < 4; ++i) {
          const double u = x - 0.5 + (i + 0.5) / 4.0, v = y - 0.5 + (j + 0.5) / 4.0;
          const Eigen::Vector3d d = T_W_C.linear() * Eigen::Vector3d((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
          const double l = (centre - o).dot(normal) / d.dot(normal);
          inside += ((o + l * d) - centre).norm() <= radius;
        }
      sw += inside;
      sx += inside * x;
      sy += inside * y;
    }
  return {sx / sw, sy / sw};
}

/// Sub-pixel disparity of left pixel (u, v) by NCC over a (2r+1)² window along the same row of the
/// right image, searched in [d0 − range, d0 + range], refined by a parabola.
std::optional<double> ncc_disparity(const cv::Mat& L, const cv::Mat& R, int u, int v, double d0, int r = 5, int range = 3) {
  if (u - r < 0 || v - r < 0 || u + r >= L.cols || v + r >= L.rows) return std::nullopt;
  auto ncc = [&](int d) {
    if (u - d - r < 0 || u - d + r >= R.cols) return -2.0;
    double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
    const int n = (2 * r + 1) * (2 * r + 1);
    for (int y = -r; y <= r; ++y)
      for (int x = -r; x <= r; ++x) {
        const double a = L.at<std::uint8_t>(v + y, u + x), b = R.at<std::uint8_t>(v + y, u - d + x);
        sa += a;
        sb += b;
        saa += a * a;
        sbb += b * b;
        sab += a * b;
      }
    const double va = saa - sa * sa / n, vb = sbb - sb * sb / n;
    if (va < 1e-6 || vb < 1e-6) return -2.0;
    return (sab - sa * sb / n) / std::sqrt(va * vb);
  };
  const int dc = static_cast<int>(std::lround(d0));
  int best = 0;
  double bs = -3;
  std::vector<double> score(static_cast<std::size_t>(2 * range + 3));
  for (int k = -range - 1; k <= range + 1; ++k) score[static_cast<std::size_t>(k + range + 1)] = ncc(dc + k);
  for (int k = -range; k <= range; ++k)
    if (score[static_cast<std::size_t>(k + range + 1)] > bs) {
      bs = score[static_cast<std::size_t>(k + range + 1)];
      best = k;
    }
  if (bs < 0.8) return std::nullopt;
  const double sm = score[static_cast<std::size_t>(best + range)], s0 = bs, sp = score[static_cast<std::size_t>(best + range + 2)];
  const double den = sm - 2 * s0 + sp;
  const double off = std::abs(den) > 1e-12 ? 0.5 * (sm - sp) / den : 0.0;
  if (std::abs(off) > 1.0) return std::nullopt;
  return dc + best + off;
}

}  // namespace

TEST(Renderer, ImagesHaveTheRigSizeAndEveryPixelSeesASurface) {
  sim::StereoRenderer r(office());
  sim::RenderOptions o;
  o.depth = true;
  const auto f = r.render(core::from_seconds(20.0), o);
  ASSERT_EQ(f.left.type(), CV_8UC1);
  ASSERT_EQ(f.right.type(), CV_8UC1);
  EXPECT_EQ(f.left.cols, 640);
  EXPECT_EQ(f.left.rows, 480);
  EXPECT_EQ(f.depth_left.type(), CV_32FC1);
  // The world is closed: no background pixel, and plenty of texture.
  EXPECT_EQ(cv::countNonZero(f.depth_left > 0), 640 * 480);
  cv::Scalar mean, sd;
  cv::meanStdDev(f.left, mean, sd);
  EXPECT_GT(sd[0], 25.0);
  EXPECT_TRUE(f.T_W_B.isApprox(core::to_isometry(office()->trajectory().pose(core::from_seconds(20.0)))));
  EXPECT_TRUE(f.T_W_CL.isApprox(f.T_W_B * office()->rig().T_B_C));
}

TEST(Renderer, DepthAndSurfaceMapsEqualAnIndependentRayCast) {
  sim::StereoRenderer r(office());
  sim::RenderOptions o;
  o.depth = o.surface_ids = o.object_ids = true;
  std::size_t checked = 0, depth_bad = 0, id_bad = 0;
  for (double t : {3.0, 14.0, 29.0, 47.0, 61.0, 90.0}) {
    const auto f = r.render(core::from_seconds(t), o);
    for (sim::Eye eye : {sim::Eye::kLeft, sim::Eye::kRight}) {
      const cv::Mat& D = eye == sim::Eye::kLeft ? f.depth_left : f.depth_right;
      const cv::Mat& S = eye == sim::Eye::kLeft ? f.surfaces_left : f.surfaces_right;
      for (int v = 3; v < 480; v += 11)
        for (int u = 2; u < 640; u += 13) {
          const auto hit = r.surface_point(core::from_seconds(t), eye, u, v);
          ASSERT_TRUE(hit);
          ++checked;
          const double Z = D.at<float>(v, u);
          if (std::abs(Z - hit->distance) > 1e-4 * hit->distance + 1e-5) ++depth_bad;
          const int code = hit->object < 0 ? static_cast<int>(hit->surface) : sim::kObjectSurfaceBase * (hit->object + 1) + static_cast<int>(hit->surface);
          if (S.at<std::int32_t>(v, u) != code) ++id_bad;
        }
    }
  }
  // Only pixels exactly on a polygon edge may disagree (coverage tie-breaks).
  EXPECT_LT(static_cast<double>(depth_bad) / checked, 1e-3) << depth_bad << " of " << checked;
  EXPECT_LT(static_cast<double>(id_bad) / checked, 2e-3) << id_bad << " of " << checked;
}

TEST(Renderer, DotTargetsLandWhereTheGroundTruthPoseProjectsThem) {
  const auto w = dots();
  ASSERT_EQ(w->posters().size(), 2u);
  sim::StereoRenderer r(w);
  const auto& cam = w->rig().left;
  const double fb = cam.fx * w->rig().baseline;
  int measured = 0;
  double worst = 0, worst_disp = 0;
  for (std::size_t p = 0; p < 2; ++p) {
    const Eigen::Vector3d c = w->posters()[p].centre_W;
    const Eigen::Vector3d n = w->surfaces()[w->posters()[p].surface].normal;
    for (double D : {0.9, 1.6, 3.0, 5.5, 8.0, 11.0}) {
      for (double lateral : {-0.35, 0.0, 0.5}) {
        for (double yaw : {-0.25, 0.0, 0.15}) {
          // Stand D metres in front of the target, offset sideways, looking roughly at it.
          const Eigen::Vector3d side = n.cross(Eigen::Vector3d::UnitZ());
          const Eigen::Vector3d at = c + D * n + lateral * side;
          if (at.x() < 0.3 || at.x() > 9.7 || at.y() < 0.3 || at.y() > 13.7) continue;
          const double heading = std::atan2(-n.y(), -n.x()) + yaw;
          const core::Pose2 pose(at.x() - 0.1 * std::cos(heading), at.y() - 0.1 * std::sin(heading), heading);
          const auto f = r.render_at(pose, 0, sim::RenderOptions{});
          const Eigen::Vector3d pl = f.T_W_CL.inverse() * c, pr = f.T_W_CR.inverse() * c;
          const auto ul = cam.project(pl), ur = cam.project(pr);
          if (!ul || !ur || !cam.in_image(*ul, 30) || !cam.in_image(*ur, 30)) continue;
          const double radius = p == 0 ? 0.05 : 0.04;
          const double r_px = cam.fx * radius / pl.z();
          const int half = static_cast<int>(std::ceil(2.2 * r_px)) + 3;
          if (!cam.in_image(*ul, half + 2) || !cam.in_image(*ur, half + 2)) continue;
          const auto ml = dark_centroid(f.left, *ul, half), mr = dark_centroid(f.right, *ur, half);
          ASSERT_TRUE(ml && mr) << "D=" << D;
          // The ideal (analytically ray-cast) image of the disk: perspective moves its centroid slightly
          // off the projected centre, so compare with the ideal centroid, and the projection loosely.
          const Eigen::Vector2d il = ideal_centroid(cam, f.T_W_CL, c, n, radius, *ul, half);
          const Eigen::Vector2d ir = ideal_centroid(cam, f.T_W_CR, c, n, radius, *ur, half);
          ++measured;
          const double e = std::max((*ml - il).norm(), (*mr - ir).norm());
          worst = std::max(worst, e);
          EXPECT_LT(e, 0.1) << "D=" << D << " lateral=" << lateral << " yaw=" << yaw;
          EXPECT_LT((*ml - *ul).norm(), 0.05 * r_px + 0.1) << "D=" << D;
          // Disparity of the known surface point: f·b/Z.
          const double de = std::abs((ml->x() - mr->x()) - fb / pl.z());
          worst_disp = std::max(worst_disp, de);
          EXPECT_LT(de, 0.25) << "D=" << D;
        }
      }
    }
  }
  EXPECT_GE(measured, 20);
  RecordProperty("dot_centroid_worst_px", std::to_string(worst));
  RecordProperty("dot_disparity_worst_px", std::to_string(worst_disp));
  std::printf("[ figures  ] dot targets: %d views, worst centroid error %.3f px, worst disparity error %.3f px\n", measured, worst,
              worst_disp);
}

TEST(Renderer, LandmarksProjectOntoTheirSurfaces) {
  sim::StereoRenderer r(office());
  sim::RenderOptions o;
  o.depth = o.surface_ids = true;
  o.moving_objects = false;
  const auto& cam = office()->rig().left;
  int seen = 0, agree = 0;
  for (double t = 2.0; t < 150.0; t += 7.3) {
    const auto f = r.render(core::from_seconds(t), o);
    for (const auto& l : office()->landmarks()) {
      const Eigen::Vector3d p = f.T_W_CL.inverse() * l.position_W;
      const auto uv = cam.project(p);
      if (!uv || !cam.in_image(*uv, 2) || p.z() < 0.3) continue;
      const int u = static_cast<int>(std::lround(uv->x())), v = static_cast<int>(std::lround(uv->y()));
      // Occluded by something nearer (within a pixel)?
      double zmin = 1e9, best = 1e9;
      for (int y = -1; y <= 1; ++y)
        for (int x = -1; x <= 1; ++x) {
          const double Z = f.depth_left.at<float>(v + y, u + x);
          zmin = std::min(zmin, Z);
          best = std::min(best, std::abs(Z - p.z()));
        }
      if (zmin < p.z() - 0.05) continue;
      ++seen;
      // Within a pixel of the projection the renderer drew this point's surface (at a silhouette
      // corner, the neighbouring pixels show the surface behind it).
      if (best < 0.01 * p.z() + 0.005) ++agree;
    }
  }
  EXPECT_GE(seen, 200);
  EXPECT_GE(static_cast<double>(agree) / seen, 0.99) << agree << "/" << seen;
}

TEST(Renderer, StereoDisparityMatchesFocalTimesBaselineOverDepth) {
  sim::StereoRenderer r(office());
  sim::RenderOptions o;
  o.depth = true;
  o.moving_objects = false;
  const auto& rig = office()->rig();
  const double fb = rig.left.fx * rig.baseline;
  std::vector<double> err;
  for (double t = 4.0; t < 150.0; t += 9.0) {
    const auto f = r.render(core::from_seconds(t), o);
    for (int v = 12; v < 468; v += 13)
      for (int u = 40; u < 630; u += 13) {
        // Only pixels on one smooth surface patch (depth varies < 2 % over the window).
        double zmin = 1e9, zmax = 0;
        for (int y = -6; y <= 6; ++y)
          for (int x = -6; x <= 6; ++x) {
            const double z = f.depth_left.at<float>(std::clamp(v + y, 0, 479), std::clamp(u + x, 0, 639));
            zmin = std::min(zmin, z);
            zmax = std::max(zmax, z);
          }
        if (zmax > 1.02 * zmin) continue;
        const double d_true = fb / f.depth_left.at<float>(v, u);
        const auto d = ncc_disparity(f.left, f.right, u, v, d_true);
        if (d) err.push_back(*d - d_true);
      }
  }
  ASSERT_GT(err.size(), 3000u);
  std::vector<double> abs_err;
  for (double e : err) abs_err.push_back(std::abs(e));
  const double within = static_cast<double>(std::count_if(abs_err.begin(), abs_err.end(), [](double e) { return e <= 0.5; })) / abs_err.size();
  std::printf("[ figures  ] stereo NCC on %zu patches: median |d - fb/Z| %.3f px, p95 %.3f px, %.1f %% within 0.5 px\n", abs_err.size(),
              core::median(abs_err), core::percentile(abs_err, 0.95), 100 * within);
  EXPECT_LT(core::median(abs_err), 0.1);
  EXPECT_GE(within, 0.98);
}

TEST(Renderer, MovingObjectPixelsAreLabelled) {
  sim::StereoRenderer r(office());
  sim::RenderOptions o;
  o.object_ids = true;
  const auto& w = *office();
  const auto& cam = w.rig().left;
  int frames_with_objects = 0, agree = 0, checked = 0;
  for (double t = 0.0; t < w.trajectory().duration_s(); t += 1.0) {
    const core::TimeNs tn = core::from_seconds(t);
    const core::Isometry3 T_C_W = r.T_W_C(w.trajectory().pose(tn), sim::Eye::kLeft).inverse();
    bool rendered = false;
    sim::StereoFrame f;
    for (std::size_t k = 0; k < w.moving_objects().size(); ++k) {
      const auto& obj = w.moving_objects()[k];
      const Eigen::Vector3d c = w.object_pose(k, tn) * Eigen::Vector3d(0, 0, 0.5 * obj.size.z());
      const auto uv = cam.project(T_C_W * c);
      if (!uv || !cam.in_image(*uv, 5)) continue;
      const auto hit = r.surface_point(tn, sim::Eye::kLeft, uv->x(), uv->y());
      if (!hit || hit->object != static_cast<int>(k)) continue;  // occluded
      if (!rendered) {
        f = r.render(tn, o);
        rendered = true;
        ++frames_with_objects;
      }
      ++checked;
      agree += f.objects_left.at<std::uint16_t>(static_cast<int>(std::lround(uv->y())), static_cast<int>(std::lround(uv->x()))) == k + 1;
    }
  }
  EXPECT_GE(frames_with_objects, 5);
  EXPECT_EQ(agree, checked);
  // Disabled per render: no object pixels at all.
  for (double t = 0.0; t < w.trajectory().duration_s(); t += 1.0) {
    sim::RenderOptions off = o;
    off.moving_objects = false;
    const auto with = r.render(core::from_seconds(t), o);
    if (cv::countNonZero(with.objects_left) == 0) continue;
    const auto without = r.render(core::from_seconds(t), off);
    EXPECT_EQ(cv::countNonZero(without.objects_left), 0);
    EXPECT_GT(cv::norm(with.left, without.left, cv::NORM_L1), 0.0);
    break;
  }
}

TEST(Renderer, NoiseAndMotionBlurChangeTheImageAsConfigured) {
  sim::StereoRenderer r(office());
  const core::TimeNs t = core::from_seconds(30.0);  // turning at a corner: strong image motion
  const auto sharp = r.render(t);
  sim::RenderOptions n;
  n.noise_sigma = 3.0;
  const auto noisy = r.render(t, n);
  cv::Mat diff;
  cv::subtract(noisy.left, sharp.left, diff, cv::noArray(), CV_32F);
  cv::Scalar mean, sd;
  cv::meanStdDev(diff, mean, sd);
  EXPECT_NEAR(mean[0], 0.0, 0.1);
  EXPECT_NEAR(sd[0], 3.0, 0.3);  // rounding to integers adds ≈ 1/12 variance
  sim::RenderOptions b;
  b.exposure_s = 0.02;
  const auto blurred = r.render(t, b);
  // Blur removes high frequencies: the Laplacian energy drops, the mean brightness does not.
  auto lap_energy = [](const cv::Mat& m) {
    cv::Mat l;
    cv::Laplacian(m, l, CV_32F);
    return cv::norm(l, cv::NORM_L2SQR);
  };
  EXPECT_LT(lap_energy(blurred.left), 0.9 * lap_energy(sharp.left));
  EXPECT_NEAR(cv::mean(blurred.left)[0], cv::mean(sharp.left)[0], 1.0);
}

TEST(Renderer, AnyPoseRendersWithoutCrashing) {
  sim::StereoRenderer r(office());
  sim::RenderOptions o;
  o.depth = o.object_ids = true;
  // Outside the building, facing away from it: nothing in view, all background (0, depth 0).
  const auto away = r.render_at(core::Pose2(-5.0, 7.0, M_PI), 0, o);
  EXPECT_EQ(cv::countNonZero(away.depth_left), 0);
  EXPECT_EQ(cv::countNonZero(away.left), 0);
  // Outside, facing it: the outer wall's back face is culled, so the inside is seen through it.
  const auto facing = r.render_at(core::Pose2(-5.0, 7.0, 0.0), 0, o);
  EXPECT_GT(cv::countNonZero(facing.depth_left), 640 * 480 / 4);
  // Inside a pillar: its faces are back faces, the rest of the world is seen.
  const auto inside = r.render_at(core::Pose2(8.0, 0.2, M_PI / 2), 0, o);
  EXPECT_GT(cv::countNonZero(inside.depth_left), 640 * 480 / 2);
  // Right against a wall (camera 1 cm from it) and a non-finite pose.
  const auto close = r.render_at(core::Pose2(15.89, 7.0, 0.0), 0, o);
  EXPECT_EQ(close.left.size(), cv::Size(640, 480));
  const auto nan = r.render_at(core::Pose2(std::nan(""), 1.0, 0.0), 0, o);
  EXPECT_EQ(nan.left.size(), cv::Size(640, 480));
  EXPECT_FALSE(r.surface_point(core::Isometry3::Identity() * Eigen::Translation3d(-5, 7, 0.5), 0, 320, 240));
}
