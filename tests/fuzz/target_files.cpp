#include "fuzz_common.hpp"
#include "place_fixtures.hpp"

#include <google/protobuf/stubs/logging.h>

#include <fstream>
#include <iterator>
#include <memory>
#include <random>

#include "dvslam/checkpoint/checkpoint.hpp"
#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/slam_pipeline.hpp"
#include "dvslam/persist/file.hpp"
#include "dvslam/place/database.hpp"
#include "dvslam/place/landmark_store.hpp"
#include "dvslam/place/vocabulary.hpp"
#include "sample_messages.hpp"

namespace dvslam::fuzz {
using namespace detail;

namespace detail {

std::shared_ptr<const place::Vocabulary> tiny_vocabulary() {
  static const auto v = [] {
    std::mt19937 rng(7);
    std::normal_distribution<float> g(0.f, 1.f);
    std::vector<std::vector<core::Descriptor>> images(6);
    for (auto& im : images)
      for (int i = 0; i < 20; ++i) {
        core::Descriptor d{};
        for (auto& x : d) x = g(rng);
        im.push_back(d);
      }
    place::VocabularyOptions o;
    o.branching = 3;
    o.levels = 2;
    o.iterations = 3;
    return std::make_shared<const place::Vocabulary>(place::Vocabulary::train(images, o).value());
  }();
  return v;
}

core::FeatureFrame place_frame(std::uint32_t seed, int features) {
  test::SampleFactory f(seed);
  auto fr = f.feature_frame(features);
  for (std::size_t i = 0; i < fr.features.size(); ++i) fr.features[i].descriptor = f.descriptor();
  return fr;
}

}  // namespace detail

int persist_file(const std::uint8_t* data, std::size_t size) {
  const std::string path = write_temp("file.bin", bytes_of(data, size));
  google::protobuf::LogSilencer quiet;  // invalid UTF-8 in string fields is logged by protobuf, then rejected
  if (auto c = checkpoint::load_checkpoint(path); !c) check_error(c.error(), "load_checkpoint");
  else check(checkpoint::validate(*c).ok(), "load_checkpoint accepted an invalid checkpoint"), note_accepted();
  if (auto v = place::Vocabulary::load(path); !v) check_error(v.error(), "Vocabulary::load");
  else note_accepted();
  if (auto d = place::PlaceDatabase::load(path, tiny_vocabulary(), {}); !d) check_error(d.error(), "PlaceDatabase::load");
  if (auto s = place::LandmarkDescriptorStore::load(path, tiny_vocabulary(), {}); !s) check_error(s.error(), "LandmarkDescriptorStore::load");
  return 0;
}

int checkpoint(const std::uint8_t* data, std::size_t size) {
  google::protobuf::LogSilencer quiet;
  auto c = checkpoint::decode(bytes_of(data, size), "<fuzz>");
  if (!c) {
    check_error(c.error(), "checkpoint::decode");
    return 0;
  }
  note_accepted();
  check(checkpoint::validate(*c).ok(), "decode accepted an invalid checkpoint");
  // Re-encoding a decoded checkpoint gives the same checkpoint.
  auto bytes = checkpoint::encode(*c);
  check(bytes.ok(), "encode of a decoded checkpoint failed");
  auto again = checkpoint::decode(*bytes, "<fuzz-again>");
  check(again.ok(), "decode of a re-encoded checkpoint failed");
  check(again->filter_state.mean.size() == c->filter_state.mean.size() && again->filter_state.landmarks.size() == c->filter_state.landmarks.size(),
        "re-encoded checkpoint differs");
  // Restore into a filter of that kind and run a step (bounded size: the fuzzer looks for crashes).
  const auto& k = c->filter_state.filter;
  if ((k == "ekf" || k == "svsf" || k == "asvsf") && c->filter_state.mean.size() <= 200 && c->filter_state.dense.size() > 0) {
    estimation::SlamPipeline p(estimation::make_filter(k, std::make_shared<estimation::StereoPointModel>()));
    auto st = checkpoint::restore(*c, p);
    if (!st) {
      check_error(st.error(), "checkpoint::restore");
      return 0;
    }
    const auto pose = p.filter().pose();
    (void)pose;
    (void)p.map();
    estimation::Control u;
    u.v = 0.1;
    u.dt = 0.05;
    p.filter().predict(u);
    std::vector<estimation::Observation> obs;
    for (auto id : p.filter().landmark_ids()) {
      estimation::Observation o;
      o.landmark_id = id;
      o.z = estimation::VecX6::Constant(3, 1.0);
      o.R = estimation::MatX6::Identity(3, 3) * 1e-2;
      obs.push_back(o);
      if (obs.size() >= 4) break;
    }
    (void)p.filter().update(obs);
  }
  return 0;
}

int place(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  google::protobuf::LogSilencer quiet;
  const std::string payload = bytes_of(data + 1, size - 1);
  const auto vocab = tiny_vocabulary();
  switch (data[0] % 3) {
    case 0: {
      auto v = place::Vocabulary::deserialize(payload, "<fuzz>");
      if (!v) {
        check_error(v.error(), "Vocabulary::deserialize");
        return 0;
      }
      note_accepted();
      std::vector<core::Descriptor> ds(3);
      for (std::size_t i = 0; i < ds.size(); ++i) ds[i].fill(static_cast<float>(i) - 1.f);
      std::vector<place::WordId> words;
      (void)v->transform(ds, &words, 1);
      for (auto w : words) check(w < v->num_words(), "Vocabulary::transform: word out of range");
      break;
    }
    case 1: {
      const std::string path = scratch() + "/db.bin";
      check(persist::write_file_atomic(path, place::PlaceDatabase::kFileKind, place::PlaceDatabase::kFileVersion, payload).ok(), "write");
      auto d = place::PlaceDatabase::load(path, vocab, {});
      if (!d) {
        check_error(d.error(), "PlaceDatabase::load");
        return 0;
      }
      note_accepted();
      (void)d->query_detailed(place_frame(11));
      break;
    }
    default: {
      const std::string path = scratch() + "/store.bin";
      check(persist::write_file_atomic(path, place::LandmarkDescriptorStore::kFileKind, place::LandmarkDescriptorStore::kFileVersion, payload)
                .ok(),
            "write");
      auto s = place::LandmarkDescriptorStore::load(path, vocab, {});
      if (!s) {
        check_error(s.error(), "LandmarkDescriptorStore::load");
        return 0;
      }
      note_accepted();
      core::Descriptor d{};
      d.fill(0.1f);
      (void)s->match(d);
      (void)s->nearest(d, 3);
      break;
    }
  }
  return 0;
}


namespace detail {

Seeds seeds_files(const std::string& target) {
  Seeds out;
  if (target == "checkpoint" || target == "persist_file") {
    // A small EKF run through the pipeline: three landmarks, one archived.
    estimation::SlamPipelineOptions po;
    po.min_track_length = 1;
    estimation::SlamPipeline p(estimation::make_filter("svsf", std::make_shared<estimation::StereoPointModel>()), po);
    p.initialize({0, 0, 0}, Eigen::Matrix3d::Identity() * 1e-4);
    for (int k = 0; k <= 4; ++k) {
      core::Odometry o;
      o.header.stamp_ns = k * 100'000'000LL;
      o.position = {0.05 * k, 0, 0};
      p.add_odometry(o);
    }
    core::FeatureFrame fr;
    fr.header.stamp_ns = 200'000'000LL;
    for (std::uint64_t id = 1; id <= 3; ++id) {
      core::Feature ft;
      ft.has_point = true;
      ft.point_B = Eigen::Vector3d(2.0, 0.3 * static_cast<double>(id), 0.5);
      ft.cov_B = Eigen::Matrix3d::Identity() * 1e-3;
      ft.track_id = id;
      ft.track_length = 3;
      fr.features.push_back(ft);
    }
    p.add_frame(fr, 0);
    auto c = checkpoint::capture(p);
    c.sequence = 1;
    c.instance = "fuzz";
    c.has_descriptors = true;
    checkpoint::LandmarkDescriptors d;
    d.landmark_id = 2;
    d.views.resize(1);
    d.views[0].fill(0.25f);
    c.descriptors.push_back(d);
    auto bytes = checkpoint::encode(c).value();
    if (target == "checkpoint") {
      out.emplace_back("svsf", bytes);
      auto sparse = c;
      sparse.filter = sparse.filter_state.filter = "seif";
      sparse.filter_state.dense.resize(0, 0);
      sparse.filter_state.xi = sparse.filter_state.mean;
      sparse.filter_state.sparse_triplets = {{0, 0, 1.0}, {1, 1, 1.0}, {2, 2, 1.0}, {3, 4, 0.5}};
      out.emplace_back("seif_sparse", checkpoint::encode(sparse).value());
    } else {
      const std::string dir = scratch();
      checkpoint::save_checkpoint(dir + "/seed.ckpt", c);
      std::ifstream in(dir + "/seed.ckpt", std::ios::binary);
      out.emplace_back("checkpoint", std::string(std::istreambuf_iterator<char>(in), {}));
      tiny_vocabulary()->save(dir + "/seed.voc");
      std::ifstream iv(dir + "/seed.voc", std::ios::binary);
      out.emplace_back("vocabulary", std::string(std::istreambuf_iterator<char>(iv), {}));
    }
  } else if (target == "place") {
    const auto vocab = tiny_vocabulary();
    add_seed(out, "vocabulary", 0, vocab->serialize());
    place::PlaceDatabase db(vocab, {});
    for (std::uint32_t s = 1; s <= 2; ++s) (void)db.add_keyframe(place_frame(s), core::Pose2(0.5 * s, 0, 0.1));
    const std::string dir = scratch();
    auto payload_of = [&](const std::string& path, const std::string& kind, std::uint32_t v) {
      return persist::read_file_verified(path, kind, v).value();
    };
    db.save(dir + "/seed.db");
    add_seed(out, "database", 1, payload_of(dir + "/seed.db", place::PlaceDatabase::kFileKind, place::PlaceDatabase::kFileVersion));
    place::LandmarkDescriptorStore st(vocab, {});
    const auto fr = place_frame(5);
    for (std::size_t i = 0; i < 4; ++i) st.add_observation(10 + i, fr.features[i].descriptor);
    st.save(dir + "/seed.store");
    add_seed(out, "landmark_store", 2,
        payload_of(dir + "/seed.store", place::LandmarkDescriptorStore::kFileKind, place::LandmarkDescriptorStore::kFileVersion));
  }
  return out;
}

}  // namespace detail
}  // namespace dvslam::fuzz
