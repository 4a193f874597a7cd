#pragma once
// Private to common/checkpoint: the protobuf codec pieces shared by checkpoints and map files.
#include <cstdint>
#include <string>

#include "checkpoint.pb.h"
#include "dvslam/core/error.hpp"
#include "dvslam/estimation/types.hpp"

namespace dvslam::checkpoint::detail {

namespace pb = dvslam::checkpoint::pb;
using estimation::LandmarkKind;

/// Landmark kinds a checkpoint or a map may hold (estimation::LandmarkKind).
bool known_kind(std::uint32_t k);
/// An "invalid" error naming the file (`what`), the field and the reason.
core::Error invalid(const std::string& what, const std::string& field, const std::string& reason);

template <class Vec>
void put(google::protobuf::RepeatedField<double>* out, const Vec& v) {
  out->Reserve(static_cast<int>(v.size()));
  for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(v.size()); ++i) out->Add(v.data()[i]);
}

void to_pb(const estimation::LandmarkEstimate& in, pb::LandmarkEstimate& out);
/// Sizes checked against the kind before anything is sized from the data.
core::Status from_pb(const pb::LandmarkEstimate& in, estimation::LandmarkEstimate& out, const std::string& what,
                     const std::string& field);

/// Little-endian float32 packing of descriptors.
void put_floats(std::string& out, const float* p, std::size_t n);
float get_float(const char* p);

}  // namespace dvslam::checkpoint::detail
