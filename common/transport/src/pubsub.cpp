#include "dvslam/transport/pubsub.hpp"

namespace dvslam::transport::detail {

std::uint64_t guid_hash(const eprosima::fastrtps::rtps::GUID_t& g) {
  // FNV-1a over the 16 bytes of the GUID (prefix + entity id).
  std::uint64_t h = 1469598103934665603ull;
  for (auto b : g.guidPrefix.value) h = (h ^ b) * 1099511628211ull;
  for (auto b : g.entityId.value) h = (h ^ b) * 1099511628211ull;
  return h;
}

SampleMeta make_meta(const eprosima::fastdds::dds::SampleInfo& info) {
  SampleMeta m;
  m.writer_id = guid_hash(info.sample_identity.writer_guid());
  m.sequence = info.sample_identity.sequence_number().to64long();
  m.source_wall_ns = info.source_timestamp.to_ns();
  m.received_wall_ns = core::wall_now_ns();
  return m;
}

void log_match(const std::string& topic, bool reader, int current, int change) {
  core::logger("transport")->debug("{} {}: {} {} matched ({:+d})", reader ? "reader" : "writer", topic, current,
                                   reader ? "writers" : "readers", change);
}

}  // namespace dvslam::transport::detail
