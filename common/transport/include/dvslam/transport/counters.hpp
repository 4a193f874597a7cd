#pragma once
/// The service counters live in core (core/counters.hpp: no DDS); transport reports them.
#include "dvslam/core/counters.hpp"

namespace dvslam::transport {
using ServiceCounters = core::ServiceCounters;
}  // namespace dvslam::transport
