#include "dvslam/vision/matching.hpp"

#include <opencv2/flann.hpp>

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>

namespace dvslam::vision {

void MatchOptions::load(core::ConfigNode& n) {
  n.get("ratio", ratio, core::Range{0.0, 1.0, false, true});
  n.get("check_laplacian", check_laplacian);
  n.get("mutual", mutual);
  n.get("max_distance", max_distance, core::Range{0.0, std::numeric_limits<double>::infinity(), false, true});
}

void FlannOptions::load(core::ConfigNode& n) {
  n.get("trees", trees, core::Range{1, 64});
  n.get("checks", checks, core::Range{1, 1e6});
}

float descriptor_distance_sq(const core::Descriptor& a, const core::Descriptor& b) {
  // Eight independent accumulators let the compiler vectorize without -ffast-math.
  float acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  for (std::size_t i = 0; i < 64; i += 8)
    for (std::size_t j = 0; j < 8; ++j) {
      const float d = a[i + j] - b[i + j];
      acc[j] += d * d;
    }
  return ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
}

namespace {

/// Whether both sets carry extended (128-D) descriptors for all their features.
bool use_extended(const FeatureSet& q, const FeatureSet& t) {
  return !q.extended.empty() && q.extended.size() == q.descriptors.size() && !t.extended.empty() &&
         t.extended.size() == t.descriptors.size();
}

/// A read-only CV_32F N×64 (or N×128 with `ext`) header over the descriptors (no copy).
cv::Mat as_mat(const FeatureSet& f, bool ext) {
  if (ext) return cv::Mat(static_cast<int>(f.extended.size()), 128, CV_32F, const_cast<float*>(f.extended[0].data()));
  return cv::Mat(static_cast<int>(f.descriptors.size()), 64, CV_32F, const_cast<float*>(f.descriptors[0].data()));
}

template <class D>
std::vector<float> squared_norms(const std::vector<D>& ds) {
  std::vector<float> n(ds.size());
  for (std::size_t i = 0; i < n.size(); ++i) {
    double s = 0;
    for (float v : ds[i]) s += static_cast<double>(v) * v;
    n[i] = static_cast<float>(s);
  }
  return n;
}

float extended_distance_sq(const ExtendedDescriptor& a, const ExtendedDescriptor& b) {
  float acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  for (std::size_t i = 0; i < 128; i += 8)
    for (std::size_t j = 0; j < 8; ++j) {
      const float d = a[i + j] - b[i + j];
      acc[j] += d * d;
    }
  return ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
}

struct Best2 {
  float d1{std::numeric_limits<float>::infinity()};
  float d2{std::numeric_limits<float>::infinity()};
  int i1{-1};
  void add(float d, int i) {
    if (d < d1) {
      d2 = d1;
      d1 = d;
      i1 = i;
    } else if (d < d2) {
      d2 = d;
    }
  }
};

bool passes(const Best2& b, const MatchOptions& o) {
  if (b.i1 < 0) return false;
  const double r2 = o.ratio * o.ratio;
  if (std::isfinite(b.d2) && !(b.d1 < r2 * b.d2)) return false;
  return std::sqrt(std::max(0.0f, b.d1)) <= o.max_distance;
}

}  // namespace

std::vector<Match> match_brute_force(const FeatureSet& query, const FeatureSet& train, const MatchOptions& options) {
  std::vector<Match> out;
  const int nq = static_cast<int>(query.descriptors.size()), nt = static_cast<int>(train.descriptors.size());
  if (nq == 0 || nt == 0) return out;
  const bool ext = use_extended(query, train);
  const cv::Mat Q = as_mat(query, ext), T = as_mat(train, ext);
  const std::vector<float> qn = ext ? squared_norms(query.extended) : squared_norms(query.descriptors);
  const std::vector<float> tn = ext ? squared_norms(train.extended) : squared_norms(train.descriptors);
  std::vector<Best2> qbest(static_cast<std::size_t>(nq));
  std::vector<Best2> tbest(options.mutual ? static_cast<std::size_t>(nt) : 0);
  const bool lap = options.check_laplacian && query.keypoints.size() == query.descriptors.size() &&
                   train.keypoints.size() == train.descriptors.size();
  constexpr int kBlock = 256;  // query rows per GEMM block: bounds memory at 256 × nt floats
  cv::Mat S;
  for (int q0 = 0; q0 < nq; q0 += kBlock) {
    const int nb = std::min(kBlock, nq - q0);
    cv::gemm(Q.rowRange(q0, q0 + nb), T, 1.0, cv::noArray(), 0.0, S, cv::GEMM_2_T);  // nb × nt dot products
    for (int a = 0; a < nb; ++a) {
      const float* srow = S.ptr<float>(a);
      const int qi = q0 + a;
      Best2& qb = qbest[static_cast<std::size_t>(qi)];
      const std::int8_t qs = lap ? query.keypoints[static_cast<std::size_t>(qi)].laplacian : 0;
      for (int ti = 0; ti < nt; ++ti) {
        if (lap && train.keypoints[static_cast<std::size_t>(ti)].laplacian != qs) continue;
        const float d =
            std::max(0.0f, qn[static_cast<std::size_t>(qi)] + tn[static_cast<std::size_t>(ti)] - 2.0f * srow[ti]);
        qb.add(d, ti);
        if (options.mutual) tbest[static_cast<std::size_t>(ti)].add(d, qi);
      }
    }
  }
  for (int qi = 0; qi < nq; ++qi) {
    const Best2& b = qbest[static_cast<std::size_t>(qi)];
    if (!passes(b, options)) continue;
    if (options.mutual && tbest[static_cast<std::size_t>(b.i1)].i1 != qi) continue;
    // Recompute the winner's distance exactly (the GEMM form loses a few digits for near-duplicates).
    const float d2 = ext ? extended_distance_sq(query.extended[static_cast<std::size_t>(qi)],
                                                train.extended[static_cast<std::size_t>(b.i1)])
                         : descriptor_distance_sq(query.descriptors[static_cast<std::size_t>(qi)],
                                                  train.descriptors[static_cast<std::size_t>(b.i1)]);
    out.push_back({qi, b.i1, std::sqrt(d2)});
  }
  return out;
}

struct FlannMatcher::Impl {
  FlannOptions options;
  FeatureSet train;  // own copy: FLANN keeps references into the data matrices
  // parts[0]: all descriptors; parts[1]: Laplacian −1; parts[2]: Laplacian +1 (with the original ids).
  struct Part {
    cv::Mat data;
    std::vector<int> ids;
    std::unique_ptr<cv::flann::Index> index;
  };
  Part parts[3];

  void build(Part& p, int sign) {
    for (std::size_t i = 0; i < train.descriptors.size(); ++i)
      if (sign == 0 || (i < train.keypoints.size() && train.keypoints[i].laplacian == sign))
        p.ids.push_back(static_cast<int>(i));
    p.data.create(static_cast<int>(p.ids.size()), 64, CV_32F);
    for (std::size_t r = 0; r < p.ids.size(); ++r) {
      const auto& d = train.descriptors[static_cast<std::size_t>(p.ids[r])];
      std::copy(d.begin(), d.end(), p.data.ptr<float>(static_cast<int>(r)));
    }
    if (p.ids.size() >= 2)
      p.index = std::make_unique<cv::flann::Index>(p.data, cv::flann::KDTreeIndexParams(options.trees),
                                                   cvflann::FLANN_DIST_L2);
  }

  /// Adds the two nearest neighbours (squared distances) among part p of each query row to out.
  void knn2(const Part& p, const FeatureSet& q, const std::vector<int>& rows, std::vector<Best2>& out) const {
    if (rows.empty() || p.ids.empty()) return;
    if (!p.index) {  // a single candidate: exact
      for (int r : rows)
        out[static_cast<std::size_t>(r)].add(
            descriptor_distance_sq(q.descriptors[static_cast<std::size_t>(r)],
                                   train.descriptors[static_cast<std::size_t>(p.ids[0])]),
            p.ids[0]);
      return;
    }
    cv::Mat qm(static_cast<int>(rows.size()), 64, CV_32F);
    for (std::size_t r = 0; r < rows.size(); ++r) {
      const auto& d = q.descriptors[static_cast<std::size_t>(rows[r])];
      std::copy(d.begin(), d.end(), qm.ptr<float>(static_cast<int>(r)));
    }
    cv::Mat idx, dist;
    p.index->knnSearch(qm, idx, dist, 2, cv::flann::SearchParams(options.checks));
    for (std::size_t r = 0; r < rows.size(); ++r)
      for (int k = 0; k < 2; ++k) {
        const int j = idx.at<int>(static_cast<int>(r), k);
        if (j < 0 || j >= static_cast<int>(p.ids.size())) continue;
        out[static_cast<std::size_t>(rows[r])].add(dist.at<float>(static_cast<int>(r), k),
                                                   p.ids[static_cast<std::size_t>(j)]);
      }
  }

  /// Two nearest train descriptors of every query descriptor.
  std::vector<Best2> nearest(const FeatureSet& q, bool lap) const {
    const int nq = static_cast<int>(q.descriptors.size());
    std::vector<Best2> best(static_cast<std::size_t>(nq));
    if (lap) {
      std::vector<int> neg, pos;
      for (int i = 0; i < nq; ++i) (q.keypoints[static_cast<std::size_t>(i)].laplacian < 0 ? neg : pos).push_back(i);
      knn2(parts[1], q, neg, best);
      knn2(parts[2], q, pos, best);
    } else {
      std::vector<int> all(static_cast<std::size_t>(nq));
      for (int i = 0; i < nq; ++i) all[static_cast<std::size_t>(i)] = i;
      knn2(parts[0], q, all, best);
    }
    return best;
  }
};

FlannMatcher::FlannMatcher(const FeatureSet& train, FlannOptions options) : impl_(std::make_unique<Impl>()) {
  impl_->options = options;
  impl_->train = train;
  for (int p = 0; p < 3; ++p) impl_->build(impl_->parts[p], p == 0 ? 0 : (p == 1 ? -1 : 1));
}
FlannMatcher::~FlannMatcher() = default;
FlannMatcher::FlannMatcher(FlannMatcher&&) noexcept = default;
FlannMatcher& FlannMatcher::operator=(FlannMatcher&&) noexcept = default;

std::vector<Match> FlannMatcher::match(const FeatureSet& query, const MatchOptions& options) const {
  std::vector<Match> out;
  if (query.descriptors.empty()) return out;
  const bool lap = options.check_laplacian && query.keypoints.size() == query.descriptors.size() &&
                   impl_->train.keypoints.size() == impl_->train.descriptors.size();
  const std::vector<Best2> best = impl_->nearest(query, lap);
  std::vector<Best2> reverse;  // nearest query of every train descriptor
  if (options.mutual) reverse = FlannMatcher(query, impl_->options).impl_->nearest(impl_->train, lap);
  for (std::size_t qi = 0; qi < best.size(); ++qi) {
    const Best2& b = best[qi];
    if (!passes(b, options)) continue;
    if (options.mutual && reverse[static_cast<std::size_t>(b.i1)].i1 != static_cast<int>(qi)) continue;
    out.push_back({static_cast<int>(qi), b.i1, std::sqrt(std::max(0.0f, b.d1))});
  }
  return out;
}

}  // namespace dvslam::vision
