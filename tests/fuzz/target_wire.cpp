#include "fuzz_common.hpp"

#include <algorithm>
#include <cstring>

#include "dvslam/transport/wire.hpp"
#include "fastcdr/exceptions/Exception.h"
#include "sample_messages.hpp"

namespace dvslam::fuzz {
using namespace detail;

namespace {

// ---------------------------------------------------------------------------------------------- wire
template <class Core>
void wire_one(const std::uint8_t* data, std::size_t size, const char* name) {
  using W = transport::Wire<Core>;
  typename W::PubSubType pst;
  eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<std::uint32_t>(size + 1));
  if (size) std::memcpy(payload.data, data, size);
  payload.length = static_cast<std::uint32_t>(size);
  typename W::Type w;
  bool ok = false;
  try {
    ok = pst.deserialize(&payload, &w);
  } catch (const eprosima::fastcdr::exception::Exception& e) {
    fail(std::string(name) + ": PubSubType::deserialize threw fastcdr " + e.what());
  } catch (const std::bad_alloc&) {
    fail(std::string(name) + ": PubSubType::deserialize threw bad_alloc");
  }
  if (!ok) return;
  transport::Limits limits;
  limits.max_image_bytes = 1 << 20;
  auto r = W::from_wire(w, limits);
  if (!r) {
    static const std::vector<std::string> kinds = {"nan", "size_mismatch", "bad_encoding", "too_large", "bad_value", "out_of_bounds", "bad_stamp"};
    check(std::find(kinds.begin(), kinds.end(), r.error().kind) != kinds.end(),
          std::string(name) + ": from_wire error kind '" + r.error().kind + "' is not a documented tag");
    check_error(r.error(), name);
    return;
  }
  note_accepted();
  // An accepted sample converts back and is accepted again (what a relay service does).
  auto again = W::from_wire(W::to_wire(*r), limits);
  check(again.ok(), std::string(name) + ": accepted sample is rejected after to_wire: " + (again ? "" : again.error().detail));
}

using WireFn = void (*)(const std::uint8_t*, std::size_t, const char*);
struct WireType {
  const char* name;
  WireFn fn;
};
const std::vector<WireType>& wire_types() {
  static const std::vector<WireType> t = {
      {"image", &wire_one<core::Image>},
      {"camera_info", &wire_one<core::CameraInfo>},
      {"odometry", &wire_one<core::Odometry>},
      {"pose", &wire_one<core::PoseWithCovarianceStamped>},
      {"feature_frame", &wire_one<core::FeatureFrame>},
      {"landmarks", &wire_one<core::LandmarkArray>},
      {"place_match", &wire_one<core::PlaceMatch>},
      {"status", &wire_one<core::ServiceStatus>},
      {"diagnostics", &wire_one<core::EstimatorDiagnostics>},
  };
  return t;
}

template <class Core>
std::string wire_seed(const Core& m) {
  using W = transport::Wire<Core>;
  typename W::PubSubType pst;
  auto w = W::to_wire(m);
  eprosima::fastrtps::rtps::SerializedPayload_t payload(pst.getSerializedSizeProvider(&w)());
  if (!pst.serialize(&w, &payload)) return {};
  return std::string(reinterpret_cast<const char*>(payload.data), payload.length);
}

}  // namespace

int wire(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const auto& t = wire_types();
  const auto& w = t[data[0] % t.size()];
  w.fn(data + 1, size - 1, w.name);
  return 0;
}


namespace detail {

Seeds seeds_wire() {
  Seeds out;
    test::SampleFactory f(3);
    add_seed(out, "image", 0, wire_seed(f.image()));
    add_seed(out, "camera_info", 1, wire_seed(f.camera_info()));
    add_seed(out, "odometry", 2, wire_seed(f.odometry()));
    add_seed(out, "pose", 3, wire_seed(f.pose()));
    add_seed(out, "feature_frame", 4, wire_seed(f.feature_frame(3)));
    add_seed(out, "landmarks", 5, wire_seed(f.landmarks(3)));
    add_seed(out, "place_match", 6, wire_seed(f.place_match(3)));
    add_seed(out, "status", 7, wire_seed(f.status()));
    add_seed(out, "diagnostics", 8, wire_seed(f.diagnostics()));
  return out;
}

}  // namespace detail
}  // namespace dvslam::fuzz
