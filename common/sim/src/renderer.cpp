#include "dvslam/sim/renderer.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "dvslam/sim/random.hpp"

namespace dvslam::sim {

namespace {

constexpr double kNear = 0.02;        // near clipping plane (m)
constexpr double kEdgeEps = 1e-4;     // pixel-centre coverage tolerance (closes cracks between polygons)
constexpr std::uint16_t kEmpty = 0xFFFF;
constexpr float kMaxAnisotropy2 = 4.0f;  // allowed (major/minor)² of the footprint before blurring more

/// log2 for positive normal floats, ≈ 0.005 accuracy, monotonic (exponent + quadratic mantissa fit).
inline float fast_log2(float x) {
  std::uint32_t bits = std::bit_cast<std::uint32_t>(x);
  const float e = static_cast<float>(static_cast<int>((bits >> 23) & 255) - 128);
  bits &= ~(255u << 23);
  bits += 127u << 23;
  const float m = std::bit_cast<float>(bits);
  return e + (-0.34484843f * m + 2.02466578f) * m - 0.67487759f;
}

inline std::uint8_t to_u8(float v) { return static_cast<std::uint8_t>(std::clamp(v + 0.5f, 0.0f, 255.0f)); }

/// Sutherland–Hodgman clipping of a camera-frame polygon against z ≥ near.
void clip_near(const std::vector<Eigen::Vector3d>& in, std::vector<Eigen::Vector3d>& out) {
  out.clear();
  const std::size_t n = in.size();
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d& a = in[i];
    const Eigen::Vector3d& b = in[(i + 1) % n];
    const bool ina = a.z() >= kNear, inb = b.z() >= kNear;
    if (ina) out.push_back(a);
    if (ina != inb) {
      const double u = (kNear - a.z()) / (b.z() - a.z());
      out.push_back(a + u * (b - a));
    }
  }
}

}  // namespace

Eigen::Vector3d point_from_depth(const core::PinholeCamera& cam, const core::Isometry3& T_W_C, double u, double v, double Z) {
  return T_W_C * Eigen::Vector3d(Z * (u - cam.cx) / cam.fx, Z * (v - cam.cy) / cam.fy, Z);
}

StereoRenderer::StereoRenderer(std::shared_ptr<const World> world, RenderOptions defaults)
    : world_(std::move(world)), defaults_(defaults) {
  if (!world_) throw std::invalid_argument("StereoRenderer: null world");
  rig_ = world_->rig();
  rig_.validate();
  if (!rig_.left.distortion.is_zero()) throw std::invalid_argument("StereoRenderer: the rig must be rectified (no distortion)");
  const auto n = static_cast<std::size_t>(rig_.left.width) * static_cast<std::size_t>(rig_.left.height);
  zbuf_.resize(n);
  idbuf_.resize(n);
  span_lo_.resize(static_cast<std::size_t>(rig_.left.height));
  span_hi_.resize(static_cast<std::size_t>(rig_.left.height));
}

core::Isometry3 StereoRenderer::T_W_C(const core::Pose2& pose, Eye eye) const {
  return core::to_isometry(pose) * (eye == Eye::kLeft ? rig_.T_B_C : world_->T_B_C_right());
}

void StereoRenderer::prepare(const core::Isometry3& T_W_C, core::TimeNs t_ns, bool objects) {
  prepared_.clear();
  const core::Isometry3 T_C_W = T_W_C.inverse();
  const auto& cam = rig_.left;
  const double fx = cam.fx, fy = cam.fy, cx = cam.cx, cy = cam.cy;
  auto add = [&](const Surface& s, const core::Isometry3& T_C_X, int object) {
    const Eigen::Matrix3d R = T_C_X.linear();
    const Eigen::Vector3d O = T_C_X * s.origin;
    const Eigen::Vector3d n = R * s.normal;
    const double dpl = n.dot(O);  // plane: n·P = dpl; the camera (origin) must be on the front side
    if (!(dpl < -1e-9)) return;
    const Eigen::Vector3d es = R * s.e_s, et = R * s.e_t;
    detail::PreparedSurface p;
    p.polygon_C.reserve(s.polygon.size());
    bool any_front = false;
    for (const auto& q : s.polygon) {
      p.polygon_C.push_back(O + q.x() * es + q.y() * et);
      any_front = any_front || p.polygon_C.back().z() >= kNear;
    }
    if (!any_front) return;
    const Texture& tex = world_->textures()[static_cast<std::size_t>(s.texture)];
    const double tpm = tex.texels_per_metre();
    // 1/Z = (n·r)/dpl with r = ((x − cx)/fx, (y − cy)/fy, 1).
    const double wa = n.x() / (fx * dpl), wb = n.y() / (fy * dpl), wc = (n.z() - n.x() * cx / fx - n.y() * cy / fy) / dpl;
    // S·(1/Z) = tpm·((e_s·r) + (s0 − e_s·O)/Z): affine in (x, y) like 1/Z.
    const double ks = s.tex_s0 - es.dot(O), kt = s.tex_t0 - et.dot(O);
    const double ea = es.x() / fx, eb = es.y() / fy, ec = es.z() - es.x() * cx / fx - es.y() * cy / fy;
    const double fa = et.x() / fx, fb = et.y() / fy, fc = et.z() - et.x() * cx / fx - et.y() * cy / fy;
    p.a = static_cast<float>(wa);
    p.b = static_cast<float>(wb);
    p.c = static_cast<float>(wc);
    p.sa = static_cast<float>(tpm * (ea + ks * wa));
    p.sb = static_cast<float>(tpm * (eb + ks * wb));
    p.sc = static_cast<float>(tpm * (ec + ks * wc));
    p.ta = static_cast<float>(tpm * (fa + kt * wa));
    p.tb = static_cast<float>(tpm * (fb + kt * wb));
    p.tc = static_cast<float>(tpm * (fc + kt * wc));
    p.texture = &tex;
    p.gain = s.gain;
    p.object_id = static_cast<std::uint16_t>(object + 1);
    p.surface_code = object < 0 ? static_cast<std::int32_t>(s.id) : kObjectSurfaceBase * (object + 1) + static_cast<std::int32_t>(s.id);
    prepared_.push_back(std::move(p));
  };
  for (const Surface& s : world_->surfaces()) add(s, T_C_W, -1);
  if (objects) {
    const auto& objs = world_->moving_objects();
    for (std::size_t k = 0; k < objs.size(); ++k) {
      const core::Isometry3 T_C_O = T_C_W * world_->object_pose(k, t_ns);
      for (const Surface& s : objs[k].surfaces) add(s, T_C_O, static_cast<int>(k));
    }
  }
  if (prepared_.size() >= kEmpty) throw std::runtime_error("StereoRenderer: too many visible surfaces");
}

void StereoRenderer::rasterize() {
  const int W = rig_.left.width, H = rig_.left.height;
  const auto& cam = rig_.left;
  std::fill(zbuf_.begin(), zbuf_.end(), 0.0f);
  std::fill(idbuf_.begin(), idbuf_.end(), kEmpty);
  std::vector<Eigen::Vector3d> clipped;
  std::vector<Eigen::Vector2d> px;
  for (std::size_t k = 0; k < prepared_.size(); ++k) {
    const auto& p = prepared_[k];
    clip_near(p.polygon_C, clipped);
    if (clipped.size() < 3) continue;
    px.clear();
    double ymin = std::numeric_limits<double>::infinity(), ymax = -ymin, xmin = ymin, xmax = -ymin;
    for (const auto& q : clipped) {
      px.emplace_back(cam.fx * q.x() / q.z() + cam.cx, cam.fy * q.y() / q.z() + cam.cy);
      ymin = std::min(ymin, px.back().y());
      ymax = std::max(ymax, px.back().y());
      xmin = std::min(xmin, px.back().x());
      xmax = std::max(xmax, px.back().x());
    }
    if (xmax < -kEdgeEps || xmin > W - 1 + kEdgeEps) continue;
    const int r0 = std::max(0, static_cast<int>(std::ceil(ymin - kEdgeEps)));
    const int r1 = std::min(H - 1, static_cast<int>(std::floor(ymax + kEdgeEps)));
    if (r0 > r1) continue;
    for (int r = r0; r <= r1; ++r) {
      span_lo_[static_cast<std::size_t>(r)] = std::numeric_limits<float>::infinity();
      span_hi_[static_cast<std::size_t>(r)] = -std::numeric_limits<float>::infinity();
    }
    const std::size_t m = px.size();
    for (std::size_t i = 0; i < m; ++i) {
      const Eigen::Vector2d& a = px[i];
      const Eigen::Vector2d& b = px[(i + 1) % m];
      const double ylo = std::min(a.y(), b.y()), yhi = std::max(a.y(), b.y());
      const int ra = std::max(r0, static_cast<int>(std::ceil(ylo - kEdgeEps)));
      const int rb = std::min(r1, static_cast<int>(std::floor(yhi + kEdgeEps)));
      const double xlo = std::min(a.x(), b.x()), xhi = std::max(a.x(), b.x());
      const double dy = b.y() - a.y();
      for (int r = ra; r <= rb; ++r) {
        double x0, x1;
        if (std::abs(dy) < 1e-12) {
          x0 = xlo;
          x1 = xhi;
        } else {
          const double x = std::clamp(a.x() + (r - a.y()) * (b.x() - a.x()) / dy, xlo, xhi);
          x0 = x1 = x;
        }
        auto& lo = span_lo_[static_cast<std::size_t>(r)];
        auto& hi = span_hi_[static_cast<std::size_t>(r)];
        lo = std::min(lo, static_cast<float>(x0));
        hi = std::max(hi, static_cast<float>(x1));
      }
    }
    const auto id = static_cast<std::uint16_t>(k);
    for (int r = r0; r <= r1; ++r) {
      const float lo = span_lo_[static_cast<std::size_t>(r)], hi = span_hi_[static_cast<std::size_t>(r)];
      if (!(lo <= hi)) continue;
      const int xa = std::max(0, static_cast<int>(std::ceil(lo - static_cast<float>(kEdgeEps))));
      const int xb = std::min(W - 1, static_cast<int>(std::floor(hi + static_cast<float>(kEdgeEps))));
      float* z = zbuf_.data() + static_cast<std::size_t>(r) * W;
      std::uint16_t* ids = idbuf_.data() + static_cast<std::size_t>(r) * W;
      const float row_c = p.b * static_cast<float>(r) + p.c;
      for (int x = xa; x <= xb; ++x) {
        const float w = p.a * static_cast<float>(x) + row_c;
        if (w > z[x]) {
          z[x] = w;
          ids[x] = id;
        }
      }
    }
  }
}

void StereoRenderer::shade(cv::Mat& image) const {
  const int W = rig_.left.width, H = rig_.left.height;
  constexpr int kLodStep = 4;  // the level of detail varies slowly: evaluate it every 4 pixels
  for (int y = 0; y < H; ++y) {
    const float fy = static_cast<float>(y);
    const float* z = zbuf_.data() + static_cast<std::size_t>(y) * W;
    const std::uint16_t* ids = idbuf_.data() + static_cast<std::size_t>(y) * W;
    std::uint8_t* out = image.ptr<std::uint8_t>(y);
    int x = 0;
    while (x < W) {
      // A run of pixels showing the same surface: its constants stay in registers.
      const std::uint16_t id = ids[x];
      int end = x + 1;
      while (end < W && ids[end] == id) ++end;
      if (id == kEmpty) {
        std::fill(out + x, out + end, std::uint8_t{0});
        x = end;
        continue;
      }
      const auto& p = prepared_[id];
      const Texture& tex = *p.texture;
      const float sa = p.sa, ta = p.ta, a = p.a, sb = p.sb, tb = p.tb, b = p.b, gain = p.gain;
      const float row_s = sb * fy + p.sc, row_t = tb * fy + p.tc;
      float lod = 0.0f;
      for (int xx = x; xx < end; ++xx) {
        const float fx = static_cast<float>(xx);
        const float inv = 1.0f / z[xx];
        const float S = (sa * fx + row_s) * inv;
        const float T = (ta * fx + row_t) * inv;
        if ((xx - x) % kLodStep == 0) {
          // Footprint of the pixel in level-0 texels: the Jacobian of (S, T) w.r.t. (x, y).
          const float dSx = (sa - S * a) * inv, dTx = (ta - T * a) * inv;
          const float dSy = (sb - S * b) * inv, dTy = (tb - T * b) * inv;
          const float lx = dSx * dSx + dTx * dTx, ly = dSy * dSy + dTy * dTy;
          const float major = std::max(lx, ly), minor = std::min(lx, ly);
          const float rho2 = std::max(minor, major * (1.0f / kMaxAnisotropy2));
          lod = rho2 > 1.0f ? 0.5f * fast_log2(rho2) : 0.0f;
        }
        out[xx] = to_u8(tex.sample(S, T, lod) * gain);
      }
      x = end;
    }
  }
}

ViewImages StereoRenderer::render_view(const core::Isometry3& T_W_C, core::TimeNs t_ns, const RenderOptions& opt,
                                       const core::Isometry3* T_W_C_open, const core::Isometry3* T_W_C_close) {
  const int W = rig_.left.width, H = rig_.left.height;
  const bool objects = opt.moving_objects.value_or(world_->moving_objects_enabled());
  prepare(T_W_C, t_ns, objects);
  rasterize();
  ViewImages out;
  out.image.create(H, W, CV_8UC1);
  shade(out.image);
  if (opt.depth) {
    out.depth.create(H, W, CV_32FC1);
    for (int y = 0; y < H; ++y) {
      float* d = out.depth.ptr<float>(y);
      const float* z = zbuf_.data() + static_cast<std::size_t>(y) * W;
      for (int x = 0; x < W; ++x) d[x] = z[x] > 0 ? 1.0f / z[x] : 0.0f;
    }
  }
  if (opt.object_ids || opt.surface_ids) {
    if (opt.object_ids) out.object_ids.create(H, W, CV_16UC1);
    if (opt.surface_ids) out.surface_ids.create(H, W, CV_32SC1);
    for (int y = 0; y < H; ++y) {
      const std::uint16_t* ids = idbuf_.data() + static_cast<std::size_t>(y) * W;
      auto* o = opt.object_ids ? out.object_ids.ptr<std::uint16_t>(y) : nullptr;
      auto* s = opt.surface_ids ? out.surface_ids.ptr<std::int32_t>(y) : nullptr;
      for (int x = 0; x < W; ++x) {
        const bool empty = ids[x] == kEmpty;
        if (o) o[x] = empty ? 0 : prepared_[ids[x]].object_id;
        if (s) s[x] = empty ? -1 : prepared_[ids[x]].surface_code;
      }
    }
  }
  const std::uint64_t noise_tag = derive_seed(static_cast<std::uint64_t>(t_ns), std::bit_cast<std::uint64_t>(T_W_C.translation().x()) ^
                                                                                  std::bit_cast<std::uint64_t>(T_W_C.translation().y()));
  // Motion blur: each pixel averages the sharp image along the streak its surface point draws during
  // the exposure (camera motion, and the object's own motion for moving-object pixels).
  if (opt.exposure_s > 0 && T_W_C_open && T_W_C_close) {
    const auto& cam = rig_.left;
    const core::TimeNs half = core::from_seconds(0.5 * opt.exposure_s);
    const core::Isometry3 T_C_W_open = T_W_C_open->inverse(), T_C_W_close = T_W_C_close->inverse();
    const std::size_t n_obj = objects ? world_->moving_objects().size() : 0;
    // M[k][e]: current camera frame → camera frame at exposure end e, for the static world (k = 0)
    // and for points moving with object k − 1.
    std::vector<std::array<Eigen::Matrix<float, 3, 4>, 2>> M(n_obj + 1);
    auto to_f = [](const core::Isometry3& T) { return Eigen::Matrix<float, 3, 4>(T.matrix().topRows<3>().cast<float>()); };
    M[0][0] = to_f(T_C_W_open * T_W_C);
    M[0][1] = to_f(T_C_W_close * T_W_C);
    for (std::size_t k = 0; k < n_obj; ++k) {
      const core::Isometry3 T_O_W = world_->object_pose(k, t_ns).inverse();
      M[k + 1][0] = to_f(T_C_W_open * world_->object_pose(k, t_ns - half) * T_O_W * T_W_C);
      M[k + 1][1] = to_f(T_C_W_close * world_->object_pose(k, t_ns + half) * T_O_W * T_W_C);
    }
    const cv::Mat sharp = out.image.clone();
    const MipLevel sharp_level{sharp.ptr<std::uint8_t>(0), sharp.cols, sharp.rows, sharp.step[0]};
    const float fx = static_cast<float>(cam.fx), fy = static_cast<float>(cam.fy), cx = static_cast<float>(cam.cx),
                cy = static_cast<float>(cam.cy);
    const int max_taps = std::max(1, opt.blur_samples);
    for (int y = 0; y < H; ++y) {
      const float* z = zbuf_.data() + static_cast<std::size_t>(y) * W;
      const std::uint16_t* ids = idbuf_.data() + static_cast<std::size_t>(y) * W;
      std::uint8_t* o = out.image.ptr<std::uint8_t>(y);
      for (int x = 0; x < W; ++x) {
        if (ids[x] == kEmpty) continue;
        const float Z = 1.0f / z[x];
        const Eigen::Vector4f P((static_cast<float>(x) - cx) / fx * Z, (static_cast<float>(y) - cy) / fy * Z, Z, 1.0f);
        const auto& Mk = M[std::min<std::size_t>(prepared_[ids[x]].object_id, n_obj)];
        const Eigen::Vector3f a = Mk[0] * P, b = Mk[1] * P;
        if (a.z() < static_cast<float>(kNear) || b.z() < static_cast<float>(kNear)) continue;
        // Offsets of the point's image position at the exposure ends relative to now.
        const float ax = fx * a.x() / a.z() + cx - static_cast<float>(x), ay = fy * a.y() / a.z() + cy - static_cast<float>(y);
        const float bx = fx * b.x() / b.z() + cx - static_cast<float>(x), by = fy * b.y() / b.z() + cy - static_cast<float>(y);
        const float dx = bx - ax, dy = by - ay;
        const float len2 = dx * dx + dy * dy;
        if (len2 < 0.25f) continue;  // streak shorter than half a pixel
        const int taps = std::clamp(static_cast<int>(std::sqrt(len2)) + 2, 2, max_taps);
        float acc = 0;
        for (int j = 0; j < taps; ++j) {
          const float u = (static_cast<float>(j) + 0.5f) / static_cast<float>(taps);
          // At time t', pixel x sees the surface point that was at x − offset(t') at time t.
          acc += sample_bilinear(sharp_level, static_cast<float>(x) - (ax + u * dx), static_cast<float>(y) - (ay + u * dy));
        }
        o[x] = to_u8(acc / static_cast<float>(taps));
      }
    }
  }
  if (opt.noise_sigma > 0) {
    Rng rng(derive_seed(derive_seed(world_->seed(), opt.noise_seed), noise_tag));
    const float sigma = static_cast<float>(opt.noise_sigma);
    for (int y = 0; y < H; ++y) {
      std::uint8_t* o = out.image.ptr<std::uint8_t>(y);
      for (int x = 0; x < W; ++x) o[x] = to_u8(static_cast<float>(o[x]) + sigma * rng.fast_normal());
    }
  }
  return out;
}

StereoFrame StereoRenderer::render_at(const core::Pose2& pose, core::TimeNs t_ns, const RenderOptions& opt) {
  StereoFrame f;
  f.t_ns = t_ns;
  f.pose = pose;
  f.T_W_B = core::to_isometry(pose);
  f.T_W_CL = T_W_C(pose, Eye::kLeft);
  f.T_W_CR = T_W_C(pose, Eye::kRight);
  RenderOptions o = opt;
  o.exposure_s = 0;
  if (o.left) {
    ViewImages v = render_view(f.T_W_CL, t_ns, o);
    f.left = v.image;
    f.depth_left = v.depth;
    f.objects_left = v.object_ids;
    f.surfaces_left = v.surface_ids;
  }
  if (o.right) {
    ViewImages v = render_view(f.T_W_CR, t_ns, o);
    f.right = v.image;
    f.depth_right = v.depth;
    f.objects_right = v.object_ids;
    f.surfaces_right = v.surface_ids;
  }
  return f;
}

StereoFrame StereoRenderer::render(core::TimeNs t_ns, const RenderOptions& opt) {
  const TrajectoryState st = world_->trajectory().state(t_ns);
  StereoFrame f;
  f.t_ns = t_ns;
  f.pose = st.pose;
  f.v = st.v;
  f.w = st.w;
  f.T_W_B = core::to_isometry(st.pose);
  f.T_W_CL = T_W_C(st.pose, Eye::kLeft);
  f.T_W_CR = T_W_C(st.pose, Eye::kRight);
  const bool blur = opt.exposure_s > 0;
  const core::TimeNs half = core::from_seconds(0.5 * opt.exposure_s);
  const core::Pose2 p_open = blur ? world_->trajectory().pose(t_ns - half) : st.pose;
  const core::Pose2 p_close = blur ? world_->trajectory().pose(t_ns + half) : st.pose;
  for (Eye eye : {Eye::kLeft, Eye::kRight}) {
    if ((eye == Eye::kLeft && !opt.left) || (eye == Eye::kRight && !opt.right)) continue;
    const core::Isometry3 Ta = T_W_C(p_open, eye), Tb = T_W_C(p_close, eye);
    ViewImages v = render_view(eye == Eye::kLeft ? f.T_W_CL : f.T_W_CR, t_ns, opt, blur ? &Ta : nullptr, blur ? &Tb : nullptr);
    if (eye == Eye::kLeft) {
      f.left = v.image;
      f.depth_left = v.depth;
      f.objects_left = v.object_ids;
      f.surfaces_left = v.surface_ids;
    } else {
      f.right = v.image;
      f.depth_right = v.depth;
      f.objects_right = v.object_ids;
      f.surfaces_right = v.surface_ids;
    }
  }
  return f;
}

std::optional<SurfaceHit> StereoRenderer::surface_point(core::TimeNs t_ns, Eye eye, double u, double v,
                                                        std::optional<bool> moving_objects) const {
  return surface_point(T_W_C(world_->trajectory().pose(t_ns), eye), t_ns, u, v, moving_objects);
}

std::optional<SurfaceHit> StereoRenderer::surface_point(const core::Isometry3& T_W_C, core::TimeNs t_ns, double u, double v,
                                                        std::optional<bool> moving_objects) const {
  const auto& cam = rig_.left;
  // Direction with unit camera-frame z: the hit's `distance` is then the depth Z.
  const Eigen::Vector3d d_C((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
  return world_->ray_cast(T_W_C.translation(), T_W_C.linear() * d_C, t_ns, moving_objects.value_or(world_->moving_objects_enabled()));
}

}  // namespace dvslam::sim
