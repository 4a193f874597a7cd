#pragma once
/// Wire traits: for every core message type, the generated DDS type, its TopicDataType, and the
/// conversions. from_wire() is the validation boundary: anything non-finite, inconsistent with its
/// header or beyond the limits is rejected with an Error whose `kind` is a stable counter tag
/// ("nan", "size_mismatch", "bad_encoding", "too_large", "bad_value", "out_of_bounds", "bad_stamp").
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>

#include "builtin_interfaces/msg/TimePubSubTypes.h"
#include "dvslam/core/error.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam_msgs/msg/EstimatorDiagnosticsPubSubTypes.h"
#include "dvslam_msgs/msg/FeatureFramePubSubTypes.h"
#include "dvslam_msgs/msg/LandmarkArrayPubSubTypes.h"
#include "dvslam_msgs/msg/PlaceMatchPubSubTypes.h"
#include "dvslam_msgs/msg/ServiceStatusPubSubTypes.h"
#include "fastcdr/exceptions/Exception.h"
#include "geometry_msgs/msg/PoseWithCovarianceStampedPubSubTypes.h"
#include "nav_msgs/msg/OdometryPubSubTypes.h"
#include "sensor_msgs/msg/CameraInfoPubSubTypes.h"
#include "sensor_msgs/msg/ImagePubSubTypes.h"

namespace dvslam::transport {

/// Bounds applied when decoding (a sample beyond them is rejected as "too_large").
struct Limits {
  std::uint32_t max_image_side{16384};
  std::uint64_t max_image_bytes{64ull << 20};
  std::size_t max_features{20000};
  std::size_t max_landmarks{2000000};
  std::size_t max_correspondences{20000};
  std::size_t max_string{4096};
  std::size_t max_counters{256};
  std::size_t max_diagnostic_values{60000};
};

/// Header stamp ⇄ builtin_interfaces/Time (sec, nanosec).
builtin_interfaces::msg::dds_::Time_ to_wire_time(core::TimeNs t);
core::Result<core::TimeNs> from_wire_time(const builtin_interfaces::msg::dds_::Time_& t);

/// The generated PubSubTypes catch only NotEnoughMemoryException in deserialize(): fastcdr's
/// BadParamException (e.g. a bool byte other than 0/1 — found by tests/fuzz) escapes it, i.e. out of
/// DataReader::take_next_sample() in a listener thread, so one malformed sample would terminate the
/// process. This wrapper turns any fastcdr exception into a failed deserialization, which Fast DDS
/// drops like any undecodable sample.
template <class Base>
class SafePubSubType : public Base {
 public:
  bool deserialize(eprosima::fastrtps::rtps::SerializedPayload_t* payload, void* data) override {
    try {
      return Base::deserialize(payload, data);
    } catch (const eprosima::fastcdr::exception::Exception&) {
      return false;
    }
  }
};

template <class Core>
struct Wire;  // specialized below

#define DVSLAM_DECLARE_WIRE(CORE, DDS, PUBSUB, TYPENAME)                                 \
  template <>                                                                            \
  struct Wire<CORE> {                                                                    \
    using Type = DDS;                                                                    \
    using PubSubType = SafePubSubType<PUBSUB>;                                           \
    static constexpr const char* kTypeName = TYPENAME;                                   \
    static Type to_wire(const CORE& m);                                                  \
    static core::Result<CORE> from_wire(const Type& w, const Limits& limits = Limits{}); \
    static std::optional<core::TimeNs> stamp(const CORE& m);                             \
  };

DVSLAM_DECLARE_WIRE(core::Image, sensor_msgs::msg::dds_::Image_, sensor_msgs::msg::dds_::Image_PubSubType,
                    "sensor_msgs::msg::dds_::Image_")
DVSLAM_DECLARE_WIRE(core::CameraInfo, sensor_msgs::msg::dds_::CameraInfo_,
                    sensor_msgs::msg::dds_::CameraInfo_PubSubType, "sensor_msgs::msg::dds_::CameraInfo_")
DVSLAM_DECLARE_WIRE(core::Odometry, nav_msgs::msg::dds_::Odometry_, nav_msgs::msg::dds_::Odometry_PubSubType,
                    "nav_msgs::msg::dds_::Odometry_")
DVSLAM_DECLARE_WIRE(core::PoseWithCovarianceStamped, geometry_msgs::msg::dds_::PoseWithCovarianceStamped_,
                    geometry_msgs::msg::dds_::PoseWithCovarianceStamped_PubSubType,
                    "geometry_msgs::msg::dds_::PoseWithCovarianceStamped_")
DVSLAM_DECLARE_WIRE(core::FeatureFrame, dvslam_msgs::msg::dds_::FeatureFrame_,
                    dvslam_msgs::msg::dds_::FeatureFrame_PubSubType, "dvslam_msgs::msg::dds_::FeatureFrame_")
DVSLAM_DECLARE_WIRE(core::LandmarkArray, dvslam_msgs::msg::dds_::LandmarkArray_,
                    dvslam_msgs::msg::dds_::LandmarkArray_PubSubType, "dvslam_msgs::msg::dds_::LandmarkArray_")
DVSLAM_DECLARE_WIRE(core::PlaceMatch, dvslam_msgs::msg::dds_::PlaceMatch_,
                    dvslam_msgs::msg::dds_::PlaceMatch_PubSubType, "dvslam_msgs::msg::dds_::PlaceMatch_")
DVSLAM_DECLARE_WIRE(core::ServiceStatus, dvslam_msgs::msg::dds_::ServiceStatus_,
                    dvslam_msgs::msg::dds_::ServiceStatus_PubSubType, "dvslam_msgs::msg::dds_::ServiceStatus_")
DVSLAM_DECLARE_WIRE(core::EstimatorDiagnostics, dvslam_msgs::msg::dds_::EstimatorDiagnostics_,
                    dvslam_msgs::msg::dds_::EstimatorDiagnostics_PubSubType,
                    "dvslam_msgs::msg::dds_::EstimatorDiagnostics_")

#undef DVSLAM_DECLARE_WIRE

/// Bytes per pixel of an image encoding, or 0 for an encoding we do not accept.
int bytes_per_pixel(const std::string& encoding);

/// What a message is after one trip through the wire: the compact FeatureFrame encoding rounds
/// (half-precision descriptors, float geometry, a symmetric covariance); every other type is exact.
/// Throws std::invalid_argument when the message does not validate.
template <class T>
T wire_rounded(const T& m) {
  auto r = Wire<T>::from_wire(Wire<T>::to_wire(m));
  if (!r.ok()) throw std::invalid_argument("wire_rounded: " + r.error().kind + ": " + r.error().detail);
  return r.value();
}

}  // namespace dvslam::transport
