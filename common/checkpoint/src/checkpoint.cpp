#include "dvslam/checkpoint/checkpoint.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>
#include <filesystem>
#include <set>

#include "checkpoint.pb.h"
#include "pb_codec.hpp"
#include "dvslam/persist/file.hpp"

namespace dvslam::checkpoint {
namespace detail {

/// Landmark kinds a checkpoint may hold (estimation::LandmarkKind).
bool known_kind(std::uint32_t k) {
  return k == static_cast<std::uint32_t>(LandmarkKind::kPoint2) || k == static_cast<std::uint32_t>(LandmarkKind::kPoint3) ||
         k == static_cast<std::uint32_t>(LandmarkKind::kInverseDepth);
}

core::Error invalid(const std::string& what, const std::string& field, const std::string& reason) {
  return core::make_error("invalid", what + ": " + field + ": " + reason);
}

void to_pb(const estimation::LandmarkEstimate& in, pb::LandmarkEstimate& out) {
  out.set_id(in.id);
  out.set_kind(static_cast<std::uint32_t>(in.kind));
  put(out.mutable_mean(), in.mean);
  put(out.mutable_covariance(), in.covariance);  // column-major storage
  out.set_observations(in.observations);
  out.set_active(in.active);
}

core::Status from_pb(const pb::LandmarkEstimate& in, estimation::LandmarkEstimate& out, const std::string& what,
                     const std::string& field) {
  if (!known_kind(in.kind())) return invalid(what, field, "unknown landmark kind " + std::to_string(in.kind()));
  out.id = in.id();
  out.kind = static_cast<LandmarkKind>(in.kind());
  const int d = estimation::landmark_dim(out.kind);
  if (in.mean_size() != d)
    return invalid(what, field + ".mean", "has " + std::to_string(in.mean_size()) + " values, kind needs " + std::to_string(d));
  if (in.covariance_size() != d * d)
    return invalid(what, field + ".covariance",
                   "has " + std::to_string(in.covariance_size()) + " values, kind needs " + std::to_string(d * d));
  out.mean.resize(d);
  std::copy(in.mean().begin(), in.mean().end(), out.mean.data());
  out.covariance.resize(d, d);
  std::copy(in.covariance().begin(), in.covariance().end(), out.covariance.data());
  out.observations = in.observations();
  out.active = in.active();
  return core::Ok{};
}

void put_floats(std::string& out, const float* p, std::size_t n) {
  static_assert(sizeof(float) == 4);
  for (std::size_t i = 0; i < n; ++i) {
    std::uint32_t u;
    std::memcpy(&u, p + i, 4);
    for (int b = 0; b < 4; ++b) out.push_back(static_cast<char>((u >> (8 * b)) & 0xff));
  }
}
float get_float(const char* p) {
  std::uint32_t u = 0;
  for (int b = 0; b < 4; ++b) u |= static_cast<std::uint32_t>(static_cast<unsigned char>(p[b])) << (8 * b);
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

}  // namespace detail

namespace {

using namespace detail;
using detail::from_pb;  // overloaded below for the filter and pipeline state
using detail::to_pb;



template <class Derived>
bool all_finite(const Eigen::DenseBase<Derived>& m) {
  return m.allFinite();
}
bool all_finite(const std::vector<double>& v) {
  return std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
}

// ---- struct → proto ----


void to_pb(const estimation::FilterSnapshot& in, pb::FilterSnapshot& out) {
  out.set_filter(in.filter);
  put(out.mutable_mean(), in.mean);
  out.set_dense_rows(static_cast<std::uint32_t>(in.dense.rows()));
  out.set_dense_cols(static_cast<std::uint32_t>(in.dense.cols()));
  put(out.mutable_dense(), in.dense);
  for (const auto& t : in.sparse_triplets) {
    out.add_triplet_rows(static_cast<std::uint32_t>(t.row()));
    out.add_triplet_cols(static_cast<std::uint32_t>(t.col()));
    out.add_triplet_values(t.value());
  }
  put(out.mutable_xi(), in.xi);
  for (const auto& s : in.landmarks) {
    auto* o = out.add_landmarks();
    o->set_id(s.id);
    o->set_kind(static_cast<std::uint32_t>(s.kind));
    o->set_observations(s.observations);
    put(o->mutable_posterior_error(), s.posterior_error);
    o->set_active(s.active);
  }
  for (double x : in.extra) out.add_extra(x);
}

void to_pb(const estimation::SlamPipeline::State& in, pb::PipelineState& out) {
  out.set_initialized(in.initialized);
  out.set_has_cursor(in.has_cursor);
  out.set_cursor_stamp_ns(in.cursor_stamp_ns);
  out.set_cursor_x(in.cursor_pose.x);
  out.set_cursor_y(in.cursor_pose.y);
  out.set_cursor_theta(in.cursor_pose.theta);
  out.set_last_v(in.last_v);
  out.set_last_w(in.last_w);
  out.set_last_frame_stamp_ns(in.last_frame_stamp_ns);
  for (const auto& [t, l] : in.aliases) {
    out.add_alias_tracks(t);
    out.add_alias_landmarks(l);
  }
  for (const auto& [t, c] : in.pending_tracks) {
    out.add_pending_tracks(t);
    out.add_pending_counts(c);
  }
  for (const auto& a : in.archive) to_pb(a, *out.add_archive());
  for (const auto& [l, f] : in.last_seen) {
    out.add_last_seen_landmarks(l);
    out.add_last_seen_frames(f);
  }
  out.set_nominal_dt(in.nominal_dt);
  out.set_frames(in.frames);
  put(out.mutable_last_m(), in.last_M);
}

// ---- proto → struct (sizes checked here, before anything is sized from the data) ----

core::Status from_pb(const pb::FilterSnapshot& in, estimation::FilterSnapshot& out, const std::string& what) {
  out.filter = in.filter();
  out.mean = Eigen::Map<const Eigen::VectorXd>(in.mean().data(), in.mean_size());
  const std::uint64_t rows = in.dense_rows(), cols = in.dense_cols();
  if (rows * cols != static_cast<std::uint64_t>(in.dense_size()))
    return invalid(what, "filter_state.dense",
                   std::to_string(in.dense_size()) + " values for " + std::to_string(rows) + "x" + std::to_string(cols));
  out.dense = Eigen::Map<const Eigen::MatrixXd>(in.dense().data(), static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(cols));
  if (in.triplet_rows_size() != in.triplet_cols_size() || in.triplet_rows_size() != in.triplet_values_size())
    return invalid(what, "filter_state.triplets", "row, column and value arrays differ in length");
  out.sparse_triplets.clear();
  out.sparse_triplets.reserve(static_cast<std::size_t>(in.triplet_rows_size()));
  for (int i = 0; i < in.triplet_rows_size(); ++i)
    out.sparse_triplets.emplace_back(static_cast<int>(std::min<std::uint32_t>(in.triplet_rows(i), 0x7fffffff)),
                                     static_cast<int>(std::min<std::uint32_t>(in.triplet_cols(i), 0x7fffffff)),
                                     in.triplet_values(i));
  out.xi = Eigen::Map<const Eigen::VectorXd>(in.xi().data(), in.xi_size());
  out.landmarks.clear();
  out.landmarks.reserve(static_cast<std::size_t>(in.landmarks_size()));
  for (int i = 0; i < in.landmarks_size(); ++i) {
    const auto& s = in.landmarks(i);
    const std::string field = "filter_state.landmarks[" + std::to_string(i) + "]";
    if (!known_kind(s.kind())) return invalid(what, field, "unknown landmark kind " + std::to_string(s.kind()));
    if (s.posterior_error_size() > 6)
      return invalid(what, field + ".posterior_error", "has " + std::to_string(s.posterior_error_size()) + " values (at most 6)");
    estimation::FilterSnapshot::Slot slot;
    slot.id = s.id();
    slot.kind = static_cast<LandmarkKind>(s.kind());
    slot.observations = s.observations();
    slot.posterior_error.resize(s.posterior_error_size());
    std::copy(s.posterior_error().begin(), s.posterior_error().end(), slot.posterior_error.data());
    slot.active = s.active();
    out.landmarks.push_back(std::move(slot));
  }
  out.extra.assign(in.extra().begin(), in.extra().end());
  return core::Ok{};
}

core::Status from_pb(const pb::PipelineState& in, estimation::SlamPipeline::State& out, const std::string& what) {
  out.initialized = in.initialized();
  out.has_cursor = in.has_cursor();
  out.cursor_stamp_ns = in.cursor_stamp_ns();
  // Not through the Pose2 constructor: wrap_angle would change the stored value (it is exact as saved).
  out.cursor_pose.x = in.cursor_x();
  out.cursor_pose.y = in.cursor_y();
  out.cursor_pose.theta = in.cursor_theta();
  out.last_v = in.last_v();
  out.last_w = in.last_w();
  out.last_frame_stamp_ns = in.last_frame_stamp_ns();
  if (in.alias_tracks_size() != in.alias_landmarks_size())
    return invalid(what, "pipeline.aliases", "track and landmark arrays differ in length");
  if (in.pending_tracks_size() != in.pending_counts_size())
    return invalid(what, "pipeline.pending_tracks", "track and count arrays differ in length");
  if (in.last_seen_landmarks_size() != in.last_seen_frames_size())
    return invalid(what, "pipeline.last_seen", "landmark and frame arrays differ in length");
  out.aliases.clear();
  for (int i = 0; i < in.alias_tracks_size(); ++i) out.aliases.emplace_back(in.alias_tracks(i), in.alias_landmarks(i));
  out.pending_tracks.clear();
  for (int i = 0; i < in.pending_tracks_size(); ++i) out.pending_tracks.emplace_back(in.pending_tracks(i), in.pending_counts(i));
  out.archive.clear();
  out.archive.resize(static_cast<std::size_t>(in.archive_size()));
  for (int i = 0; i < in.archive_size(); ++i) {
    auto st = from_pb(in.archive(i), out.archive[static_cast<std::size_t>(i)], what, "pipeline.archive[" + std::to_string(i) + "]");
    if (!st) return st;
  }
  out.last_seen.clear();
  for (int i = 0; i < in.last_seen_landmarks_size(); ++i) out.last_seen.emplace_back(in.last_seen_landmarks(i), in.last_seen_frames(i));
  out.nominal_dt = in.nominal_dt();
  out.frames = in.frames();
  if (in.last_m_size() != 4) return invalid(what, "pipeline.last_m", "has " + std::to_string(in.last_m_size()) + " values (2x2 needs 4)");
  std::copy(in.last_m().begin(), in.last_m().end(), out.last_M.data());
  return core::Ok{};
}


/// Parses `<prefix>-<digits>.ckpt`; false for anything else.
bool parse_name(const std::string& name, const std::string& prefix, std::uint64_t& seq) {
  const std::string suffix = ".ckpt";
  if (name.size() <= prefix.size() + 1 + suffix.size()) return false;
  if (name.compare(0, prefix.size(), prefix) != 0 || name[prefix.size()] != '-') return false;
  if (name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0) return false;
  const std::string digits = name.substr(prefix.size() + 1, name.size() - prefix.size() - 1 - suffix.size());
  if (digits.empty() || digits.size() > 19) return false;
  seq = 0;
  for (char c : digits) {
    if (c < '0' || c > '9') return false;
    seq = seq * 10 + static_cast<std::uint64_t>(c - '0');
  }
  return true;
}

}  // namespace

Checkpoint capture(const estimation::SlamPipeline& pipeline) {
  Checkpoint c;
  c.filter_state = pipeline.filter().snapshot();
  c.filter = c.filter_state.filter;
  c.pipeline = pipeline.state();
  c.stamp_ns = c.pipeline.last_frame_stamp_ns;
  c.last_odometry_stamp_ns = pipeline.last_odometry_stamp();
  c.has_descriptors = true;
  const auto descriptors = pipeline.descriptors().sorted();
  c.descriptors.reserve(descriptors.size());
  for (const auto& [id, d] : descriptors) c.descriptors.push_back({id, {d}, 1});
  return c;
}

core::Status restore(const Checkpoint& checkpoint, estimation::SlamPipeline& pipeline) {
  if (pipeline.filter().kind() != checkpoint.filter_state.filter)
    return core::make_error("wrong_filter", "checkpoint of a '" + checkpoint.filter_state.filter + "' filter cannot restore a '" +
                                                pipeline.filter().kind() + "' filter");
  // One filter has one measurement model, hence one landmark kind: a checkpoint whose landmarks are of
  // another kind (another model, or a hostile file) would be read with the wrong dimensions.
  const auto kind = pipeline.filter().model().landmark_kind();
  for (const auto& s : checkpoint.filter_state.landmarks)
    if (s.kind != kind)
      return core::make_error("invalid", "landmark " + std::to_string(s.id) + " is of kind " + std::to_string(static_cast<int>(s.kind)) +
                                             ", the filter's model uses kind " + std::to_string(static_cast<int>(kind)));
  for (const auto& a : checkpoint.pipeline.archive)
    if (a.kind != kind)
      return core::make_error("invalid", "archived landmark " + std::to_string(a.id) + " is of kind " +
                                             std::to_string(static_cast<int>(a.kind)) + ", the filter's model uses kind " +
                                             std::to_string(static_cast<int>(kind)));
  try {
    pipeline.filter().restore(checkpoint.filter_state);
  } catch (const std::exception& e) {
    return core::make_error("invalid", std::string("filter refused the snapshot: ") + e.what());
  }
  pipeline.restore(checkpoint.pipeline);
  for (const auto& d : checkpoint.descriptors)  // the first view: the one the pipeline keeps
    if (!d.views.empty()) pipeline.descriptors().offer(d.landmark_id, d.views.front());
  return core::Ok{};
}

core::Status validate(const Checkpoint& c, const std::string& what) {
  const auto& f = c.filter_state;
  if (f.filter.empty()) return invalid(what, "filter_state.filter", "empty filter kind");
  if (c.filter != f.filter) return invalid(what, "filter", "'" + c.filter + "' differs from filter_state.filter '" + f.filter + "'");
  const Eigen::Index n = f.mean.size();
  if (n < 3) return invalid(what, "filter_state.mean", "has " + std::to_string(n) + " values (at least the 3 of the pose)");
  if (!all_finite(f.mean)) return invalid(what, "filter_state.mean", "non-finite value");
  std::int64_t expected = 3;
  std::set<std::uint64_t> ids;
  for (std::size_t i = 0; i < f.landmarks.size(); ++i) {
    const auto& s = f.landmarks[i];
    const std::string field = "filter_state.landmarks[" + std::to_string(i) + "]";
    if (!known_kind(static_cast<std::uint32_t>(s.kind))) return invalid(what, field, "unknown landmark kind");
    if (!ids.insert(s.id).second) return invalid(what, field, "duplicate landmark id " + std::to_string(s.id));
    if (s.posterior_error.size() > 6) return invalid(what, field + ".posterior_error", "more than 6 values");
    if (!all_finite(s.posterior_error)) return invalid(what, field + ".posterior_error", "non-finite value");
    expected += estimation::landmark_dim(s.kind);
  }
  if (expected != n)
    return invalid(what, "filter_state.mean",
                   "has " + std::to_string(n) + " values but the pose and " + std::to_string(f.landmarks.size()) +
                       " landmarks need " + std::to_string(expected));
  if (f.dense.size() == 0 && f.sparse_triplets.empty())
    return invalid(what, "filter_state", "neither a dense matrix nor sparse triplets");
  if (f.dense.size() != 0) {
    if (f.dense.rows() != n || f.dense.cols() != n)
      return invalid(what, "filter_state.dense",
                     "is " + std::to_string(f.dense.rows()) + "x" + std::to_string(f.dense.cols()) + ", mean has n = " + std::to_string(n));
    if (!all_finite(f.dense)) return invalid(what, "filter_state.dense", "non-finite value");
  }
  for (std::size_t i = 0; i < f.sparse_triplets.size(); ++i) {
    const auto& t = f.sparse_triplets[i];
    if (t.row() < 0 || t.col() < 0 || t.row() >= n || t.col() >= n)
      return invalid(what, "filter_state.triplets[" + std::to_string(i) + "]",
                     "index (" + std::to_string(t.row()) + ", " + std::to_string(t.col()) + ") outside " + std::to_string(n) + "x" +
                         std::to_string(n));
    if (!std::isfinite(t.value())) return invalid(what, "filter_state.triplets[" + std::to_string(i) + "]", "non-finite value");
  }
  if (f.xi.size() != 0 && f.xi.size() != n)
    return invalid(what, "filter_state.xi", "has " + std::to_string(f.xi.size()) + " values, mean has n = " + std::to_string(n));
  if (!all_finite(f.xi)) return invalid(what, "filter_state.xi", "non-finite value");
  if (!all_finite(f.extra)) return invalid(what, "filter_state.extra", "non-finite value");

  const auto& p = c.pipeline;
  if (!std::isfinite(p.cursor_pose.x) || !std::isfinite(p.cursor_pose.y) || !std::isfinite(p.cursor_pose.theta))
    return invalid(what, "pipeline.cursor_pose", "non-finite value");
  if (!std::isfinite(p.last_v) || !std::isfinite(p.last_w)) return invalid(what, "pipeline.last_v/last_w", "non-finite value");
  if (!all_finite(p.last_M)) return invalid(what, "pipeline.last_m", "non-finite value");
  if (!std::isfinite(p.nominal_dt) || p.nominal_dt < 0) return invalid(what, "pipeline.nominal_dt", "not a finite value ≥ 0");
  std::set<std::uint64_t> archived;
  for (std::size_t i = 0; i < p.archive.size(); ++i) {
    const auto& a = p.archive[i];
    const std::string field = "pipeline.archive[" + std::to_string(i) + "]";
    if (!known_kind(static_cast<std::uint32_t>(a.kind))) return invalid(what, field, "unknown landmark kind");
    const int d = estimation::landmark_dim(a.kind);
    if (a.mean.size() != d || a.covariance.rows() != d || a.covariance.cols() != d)
      return invalid(what, field, "mean/covariance size does not match the landmark kind");
    if (!all_finite(a.mean) || !all_finite(a.covariance)) return invalid(what, field, "non-finite value");
    if (!archived.insert(a.id).second) return invalid(what, field, "duplicate archived landmark id " + std::to_string(a.id));
    if (ids.count(a.id)) return invalid(what, field, "landmark " + std::to_string(a.id) + " is both in the filter and archived");
  }
  if (c.has_descriptors) {
    std::set<std::uint64_t> with_desc;
    for (std::size_t i = 0; i < c.descriptors.size(); ++i) {
      const auto& d = c.descriptors[i];
      const std::string field = "descriptors[" + std::to_string(i) + "]";
      if (!with_desc.insert(d.landmark_id).second)
        return invalid(what, field, "duplicate landmark id " + std::to_string(d.landmark_id));
      for (const auto& v : d.views)
        if (!std::all_of(v.begin(), v.end(), [](float x) { return std::isfinite(x); }))
          return invalid(what, field, "non-finite descriptor value");
    }
  } else if (!c.descriptors.empty()) {
    return invalid(what, "descriptors", "present but has_descriptors is false");
  }
  return core::Ok{};
}

core::Result<std::string> encode(const Checkpoint& c) {
  pb::EstimatorCheckpoint m;
  m.set_sequence(c.sequence);
  m.set_filter(c.filter);
  m.set_instance(c.instance);
  m.set_stamp_ns(c.stamp_ns);
  m.set_last_odometry_sequence(c.last_odometry_sequence);
  m.set_last_odometry_stamp_ns(c.last_odometry_stamp_ns);
  to_pb(c.filter_state, *m.mutable_filter_state());
  to_pb(c.pipeline, *m.mutable_pipeline());
  m.set_has_descriptors(c.has_descriptors);
  m.set_descriptor_dim(kDescriptorDim);
  for (const auto& d : c.descriptors) {
    auto* o = m.add_descriptors();
    o->set_landmark_id(d.landmark_id);
    o->set_num_views(static_cast<std::uint32_t>(d.views.size()));
    o->set_observations(d.observations);
    std::string bytes;
    bytes.reserve(d.views.size() * kDescriptorDim * 4);
    for (const auto& v : d.views) put_floats(bytes, v.data(), v.size());
    o->set_descriptors(std::move(bytes));
  }
  std::string out;
  if (!m.SerializeToString(&out)) return core::make_error("serialize", "cannot serialize checkpoint (larger than 2 GiB?)");
  return out;
}

core::Result<Checkpoint> decode(const std::string& payload, const std::string& what) {
  pb::EstimatorCheckpoint m;
  if (!m.ParseFromString(payload)) return core::make_error("parse", what + ": payload is not a valid estimator checkpoint");
  Checkpoint c;
  c.sequence = m.sequence();
  c.filter = m.filter();
  c.instance = m.instance();
  c.stamp_ns = m.stamp_ns();
  c.last_odometry_sequence = m.last_odometry_sequence();
  c.last_odometry_stamp_ns = m.last_odometry_stamp_ns();
  if (auto st = from_pb(m.filter_state(), c.filter_state, what); !st) return st.error();
  if (auto st = from_pb(m.pipeline(), c.pipeline, what); !st) return st.error();
  c.has_descriptors = m.has_descriptors();
  if (c.has_descriptors && m.descriptor_dim() != static_cast<std::uint32_t>(kDescriptorDim))
    return invalid(what, "descriptor_dim", std::to_string(m.descriptor_dim()) + " (this program reads " +
                                               std::to_string(kDescriptorDim) + "-float descriptors)");
  c.descriptors.reserve(static_cast<std::size_t>(m.descriptors_size()));
  for (int i = 0; i < m.descriptors_size(); ++i) {
    const auto& d = m.descriptors(i);
    const std::uint64_t bytes = static_cast<std::uint64_t>(d.num_views()) * kDescriptorDim * 4;
    if (d.descriptors().size() != bytes)
      return invalid(what, "descriptors[" + std::to_string(i) + "]",
                     std::to_string(d.descriptors().size()) + " bytes for " + std::to_string(d.num_views()) + " views");
    LandmarkDescriptors out;
    out.landmark_id = d.landmark_id();
    out.observations = d.observations();
    out.views.resize(d.num_views());
    const char* p = d.descriptors().data();
    for (auto& v : out.views)
      for (auto& x : v) {
        x = get_float(p);
        p += 4;
      }
    c.descriptors.push_back(std::move(out));
  }
  if (auto st = validate(c, what); !st) return st.error();
  return c;
}

core::Status save_checkpoint(const std::string& path, const Checkpoint& checkpoint) {
  if (auto st = validate(checkpoint, path); !st) return st;
  auto bytes = encode(checkpoint);
  if (!bytes) return bytes.error();
  return persist::write_file_atomic(path, kFileKind, kSchemaVersion, *bytes, "dvslam-estimator");
}

core::Result<Checkpoint> load_checkpoint(const std::string& path) {
  auto payload = persist::read_file_verified(path, kFileKind, kSchemaVersion);
  if (!payload) return payload.error();
  return decode(*payload, path);
}

std::string checkpoint_path(const std::string& dir, const std::string& prefix, std::uint64_t sequence) {
  std::string digits = std::to_string(sequence);
  if (digits.size() < 12) digits.insert(0, 12 - digits.size(), '0');
  return (std::filesystem::path(dir) / (prefix + "-" + digits + ".ckpt")).string();
}

std::vector<CheckpointFile> list_checkpoints(const std::string& dir, const std::string& prefix) {
  std::vector<CheckpointFile> out;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
    std::uint64_t seq = 0;
    if (!parse_name(e.path().filename().string(), prefix, seq)) continue;
    std::error_code ec2;
    if (!e.is_regular_file(ec2)) continue;
    out.push_back({e.path().string(), seq});
  }
  std::sort(out.begin(), out.end(), [](const CheckpointFile& a, const CheckpointFile& b) {
    return a.sequence != b.sequence ? a.sequence > b.sequence : a.path > b.path;
  });
  return out;
}

core::Result<std::string> save_rotating(const std::string& dir, const std::string& prefix, const Checkpoint& checkpoint,
                                        int keep) {
  const std::string path = checkpoint_path(dir, prefix, checkpoint.sequence);
  if (auto st = save_checkpoint(path, checkpoint); !st) return st.error();
  const auto files = list_checkpoints(dir, prefix);
  for (std::size_t i = static_cast<std::size_t>(std::max(keep, 1)); i < files.size(); ++i) {
    std::error_code ec;
    std::filesystem::remove(files[i].path, ec);
  }
  return path;
}

core::Result<LoadedCheckpoint> newest_valid_checkpoint(const std::string& dir, const std::string& prefix) {
  LoadedCheckpoint out;
  const auto files = list_checkpoints(dir, prefix);
  for (const auto& f : files) {
    auto c = load_checkpoint(f.path);
    if (c) {
      out.checkpoint = std::move(*c);
      out.path = f.path;
      return out;
    }
    out.skipped.push_back({f.path, c.error()});
  }
  std::string detail = files.empty() ? "no checkpoint '" + prefix + "-<seq>.ckpt' in '" + dir + "'"
                                     : "no valid checkpoint among " + std::to_string(files.size()) + " in '" + dir + "':";
  for (const auto& s : out.skipped) detail += " " + s.path + " (" + s.error.kind + ": " + s.error.detail + ");";
  return core::make_error("not_found", detail);
}

}  // namespace dvslam::checkpoint
