#include "dvslam/core/options.hpp"

#include <sstream>

namespace dvslam::core {

std::string range_text(const Range& r) {
  std::ostringstream s;
  s << (r.lo_open ? "(" : "[") << r.lo << ", " << r.hi << (r.hi_open ? ")" : "]");
  return s.str();
}

}  // namespace dvslam::core
