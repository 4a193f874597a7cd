#include "dvslam/sim/trajectory.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace dvslam::sim {

namespace {

// 5-point Gauss–Legendre nodes and weights on [-1, 1].
constexpr double kGlX[5] = {-0.9061798459386640, -0.5384693101056831, 0.0, 0.5384693101056831, 0.9061798459386640};
constexpr double kGlW[5] = {0.2369268850561891, 0.4786286704993665, 0.5688888888888889, 0.4786286704993665,
                            0.2369268850561891};

double cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

}  // namespace

std::vector<Eigen::Vector2d> Trajectory::rounded_polygon(const std::vector<Eigen::Vector2d>& corners, double radius) {
  const int n = static_cast<int>(corners.size());
  if (n < 3) throw std::invalid_argument("trajectory: a rounded polygon needs at least 3 corners");
  if (!(radius >= 0)) throw std::invalid_argument("trajectory: corner radius must be ≥ 0");
  std::vector<Eigen::Vector2d> dir(n);
  std::vector<double> len(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d e = corners[(i + 1) % n] - corners[i];
    len[i] = e.norm();
    if (!(len[i] > 1e-6)) throw std::invalid_argument("trajectory: repeated corner " + std::to_string(i));
    dir[i] = e / len[i];
  }
  // Tangent distance of the circular turn at each corner: d = R tan(φ/2).
  std::vector<double> tan_d(n);
  std::vector<double> turn(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d& a = dir[(i + n - 1) % n];
    const Eigen::Vector2d& b = dir[i];
    turn[i] = std::atan2(cross2(a, b), a.dot(b));
    if (std::abs(turn[i]) > std::numbers::pi * 0.95)
      throw std::invalid_argument("trajectory: corner " + std::to_string(i) + " turns back on itself");
    tan_d[i] = radius * std::tan(std::abs(turn[i]) / 2.0);
  }
  for (int i = 0; i < n; ++i) {
    if (tan_d[i] + tan_d[(i + 1) % n] > len[i] + 1e-9)
      throw std::invalid_argument("trajectory: corner radius " + std::to_string(radius) + " too large for edge " +
                                  std::to_string(i) + " (" + std::to_string(len[i]) + " m)");
  }
  std::vector<Eigen::Vector2d> knots;
  std::size_t start_index = 0;
  auto push = [&](const Eigen::Vector2d& p) {
    if (knots.empty() || (knots.back() - p).norm() > 1e-6) knots.push_back(p);
  };
  for (int i = 0; i < n; ++i) {
    const int j = (i + 1) % n;
    const Eigen::Vector2d A = corners[i] + dir[i] * tan_d[i];
    const Eigen::Vector2d B = corners[j] - dir[i] * tan_d[j];
    const double straight = (B - A).norm();
    const int m = 2 * std::max(1, static_cast<int>(std::ceil(straight / 4.0)));  // even: the midpoint is a knot
    for (int k = 0; k <= m; ++k) {
      push(A + (B - A) * (static_cast<double>(k) / m));
      if (i == 0 && k == m / 2) start_index = knots.size() - 1;
    }
    // Interior points of the circular turn at corner j (one every ≤ 30°).
    const double phi = turn[j];
    if (tan_d[j] > 0 && std::abs(phi) > 1e-9) {
      const Eigen::Vector2d left(-dir[i].y(), dir[i].x());
      const Eigen::Vector2d center = B + left * (phi > 0 ? radius : -radius);
      const int pieces = std::max(2, static_cast<int>(std::ceil(std::abs(phi) / (std::numbers::pi / 6))));
      const Eigen::Vector2d r0 = B - center;
      for (int k = 1; k < pieces; ++k) {
        const double a = phi * k / pieces;
        const Eigen::Vector2d rk(std::cos(a) * r0.x() - std::sin(a) * r0.y(), std::sin(a) * r0.x() + std::cos(a) * r0.y());
        push(center + rk);
      }
    }
  }
  if ((knots.front() - knots.back()).norm() < 1e-6) knots.pop_back();
  std::rotate(knots.begin(), knots.begin() + static_cast<std::ptrdiff_t>(start_index), knots.end());
  return knots;
}

Trajectory::Trajectory(std::vector<Eigen::Vector2d> waypoints, TrajectoryOptions options)
    : knots_(std::move(waypoints)), options_(options) {
  const int n = static_cast<int>(knots_.size());
  if (n < 3) throw std::invalid_argument("trajectory: need at least 3 waypoints (got " + std::to_string(n) + ")");
  if (options_.laps < 1) throw std::invalid_argument("trajectory: laps must be ≥ 1");
  if (!(options_.speed > 0) || !std::isfinite(options_.speed)) throw std::invalid_argument("trajectory: speed must be > 0");
  if (!(options_.ramp_s >= 0) || !std::isfinite(options_.ramp_s)) throw std::invalid_argument("trajectory: ramp must be ≥ 0");
  h_.resize(n);
  for (int i = 0; i < n; ++i) {
    if (!knots_[i].allFinite()) throw std::invalid_argument("trajectory: waypoint " + std::to_string(i) + " is not finite");
    h_[i] = (knots_[(i + 1) % n] - knots_[i]).norm();
    if (!(h_[i] > 1e-6)) throw std::invalid_argument("trajectory: waypoints " + std::to_string(i) + " and " +
                                                     std::to_string((i + 1) % n) + " coincide");
  }
  // Periodic cubic spline (chord-length parameter): cyclic system for the second derivatives M.
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, n);
  Eigen::MatrixXd rhs(n, 2);
  for (int i = 0; i < n; ++i) {
    const int im = (i + n - 1) % n, ip = (i + 1) % n;
    A(i, im) += h_[im];
    A(i, i) += 2.0 * (h_[im] + h_[i]);
    A(i, ip) += h_[i];
    const Eigen::Vector2d r = 6.0 * ((knots_[ip] - knots_[i]) / h_[i] - (knots_[i] - knots_[im]) / h_[im]);
    rhs.row(i) = r.transpose();
  }
  const Eigen::MatrixXd M = A.partialPivLu().solve(rhs);
  M_.resize(n);
  for (int i = 0; i < n; ++i) M_[i] = M.row(i).transpose();

  s_table_.assign(static_cast<std::size_t>(n) * kSub + 1, 0.0);
  double s = 0;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < kSub; ++j) {
      s_table_[static_cast<std::size_t>(i) * kSub + j] = s;
      s += arc_length(i, h_[i] * j / kSub, h_[i] * (j + 1) / kSub);
    }
  }
  s_table_.back() = s;
  length_ = s;

  const double D = total_distance();
  const double V = options_.speed, Tr = options_.ramp_s;
  if (D < V * Tr) throw std::invalid_argument("trajectory: path too short for the speed ramp");
  cruise_s_ = (D - V * Tr) / V;
  duration_s_ = cruise_s_ + 2.0 * Tr;
  if (!std::isfinite(options_.start_offset)) throw std::invalid_argument("trajectory: start offset must be finite");
}

Trajectory::Eval Trajectory::eval(int i, double tau) const {
  const int n = static_cast<int>(knots_.size());
  const int j = (i + 1) % n;
  const double h = h_[i];
  const double a = h - tau, b = tau;
  const Eigen::Vector2d& P0 = knots_[i];
  const Eigen::Vector2d& P1 = knots_[j];
  const Eigen::Vector2d& M0 = M_[i];
  const Eigen::Vector2d& M1 = M_[j];
  const Eigen::Vector2d c0 = P0 / h - M0 * h / 6.0;
  const Eigen::Vector2d c1 = P1 / h - M1 * h / 6.0;
  Eval e;
  e.p = M0 * (a * a * a) / (6 * h) + M1 * (b * b * b) / (6 * h) + c0 * a + c1 * b;
  e.d1 = -M0 * (a * a) / (2 * h) + M1 * (b * b) / (2 * h) - c0 + c1;
  e.d2 = M0 * a / h + M1 * b / h;
  return e;
}

double Trajectory::arc_length(int seg, double a, double b) const {
  const double mid = 0.5 * (a + b), half = 0.5 * (b - a);
  double sum = 0;
  for (int k = 0; k < 5; ++k) sum += kGlW[k] * speed_at_param(seg, mid + half * kGlX[k]);
  return sum * half;
}

void Trajectory::locate(double s, int& seg, double& tau) const {
  s = std::fmod(s, length_);
  if (s < 0) s += length_;
  auto it = std::upper_bound(s_table_.begin(), s_table_.end(), s);
  std::size_t k = static_cast<std::size_t>(std::max<std::ptrdiff_t>(0, (it - s_table_.begin()) - 1));
  k = std::min(k, s_table_.size() - 2);
  seg = static_cast<int>(k / kSub);
  const int j = static_cast<int>(k % kSub);
  const double t0 = h_[seg] * j / kSub, t1 = h_[seg] * (j + 1) / kSub;
  const double s0 = s_table_[k];
  // Newton on f(τ) = s0 + ∫_{t0}^{τ} |r'| − s, bracketed to [t0, t1].
  double t = t0 + (s - s0) / std::max(1e-12, speed_at_param(seg, t0));
  for (int it2 = 0; it2 < 6; ++it2) {
    t = std::clamp(t, t0, t1);
    const double f = s0 + arc_length(seg, t0, t) - s;
    const double df = std::max(1e-12, speed_at_param(seg, t));
    const double step = f / df;
    t -= step;
    if (std::abs(step) < 1e-13) break;
  }
  tau = std::clamp(t, t0, t1);
}

Eigen::Vector2d Trajectory::point_at(double s) const {
  int seg;
  double tau;
  locate(s, seg, tau);
  return eval(seg, tau).p;
}

double Trajectory::heading_at(double s) const {
  int seg;
  double tau;
  locate(s, seg, tau);
  const Eigen::Vector2d d = eval(seg, tau).d1;
  return std::atan2(d.y(), d.x());
}

double Trajectory::curvature_at(double s) const {
  int seg;
  double tau;
  locate(s, seg, tau);
  const Eval e = eval(seg, tau);
  const double sp = e.d1.norm();
  return cross2(e.d1, e.d2) / (sp * sp * sp);
}

double Trajectory::distance_at(double t) const {
  const double V = options_.speed, Tr = options_.ramp_s, D = total_distance();
  if (t <= 0) return 0.0;
  if (t >= duration_s_) return D;
  if (Tr <= 0) return std::min(D, V * t);
  auto ramp = [&](double tt) {  // ∫0^tt V·smoothstep(τ/Tr) dτ
    const double x = tt / Tr;
    return V * Tr * (x * x * x - 0.5 * x * x * x * x);
  };
  if (t < Tr) return ramp(t);
  if (t < Tr + cruise_s_) return 0.5 * V * Tr + V * (t - Tr);
  return D - ramp(duration_s_ - t);
}

TrajectoryState Trajectory::state(core::TimeNs t_ns) const {
  const double t = core::to_seconds(t_ns);
  const double V = options_.speed, Tr = options_.ramp_s;
  TrajectoryState st;
  st.t_ns = t_ns;
  st.distance = distance_at(t);
  double v = 0;
  if (t > 0 && t < duration_s_) {
    if (Tr <= 0) {
      v = V;
    } else {
      const double tt = std::min(t, duration_s_ - t);
      const double x = std::min(1.0, tt / Tr);
      v = V * x * x * (3.0 - 2.0 * x);
    }
  }
  int seg;
  double tau;
  locate(st.distance + options_.start_offset, seg, tau);
  const Eval e = eval(seg, tau);
  const double sp = e.d1.norm();
  st.curvature = cross2(e.d1, e.d2) / (sp * sp * sp);
  st.pose = core::Pose2(e.p.x(), e.p.y(), std::atan2(e.d1.y(), e.d1.x()));
  st.v = v;
  st.w = st.curvature * v;
  st.lap = std::clamp(static_cast<int>(std::floor(st.distance / length_)), 0, options_.laps - 1);
  return st;
}

std::vector<Eigen::Vector2d> Trajectory::polyline(double step) const {
  std::vector<Eigen::Vector2d> out;
  const int m = std::max(3, static_cast<int>(std::ceil(length_ / std::max(step, 1e-4))));
  out.reserve(m);
  for (int k = 0; k < m; ++k) out.push_back(point_at(length_ * k / m));
  return out;
}

double Trajectory::signed_area() const {
  const auto pts = polyline(0.02);
  double a = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) a += cross2(pts[i], pts[(i + 1) % pts.size()]);
  return 0.5 * a;
}

std::vector<core::TimeNs> frame_times(core::TimeNs begin_ns, core::TimeNs end_ns, double rate_hz) {
  if (!(rate_hz > 0) || !std::isfinite(rate_hz)) throw std::invalid_argument("frame_times: rate must be > 0");
  std::vector<core::TimeNs> out;
  for (std::int64_t k = 0;; ++k) {
    const core::TimeNs t = begin_ns + static_cast<core::TimeNs>(std::llround(static_cast<double>(k) * 1e9 / rate_hz));
    if (t > end_ns) break;
    out.push_back(t);
  }
  return out;
}

}  // namespace dvslam::sim
