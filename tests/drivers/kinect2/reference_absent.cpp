// Built when the reference sources are absent: the oracle reports itself unavailable.
#include "tests/drivers/kinect2/reference_oracle.hpp"

namespace kinect2_oracle {
bool available() { return false; }
bool decode(const uint8_t*, std::size_t, const float*, const float*, const int16_t*, const uint8_t*, std::size_t,
            float*, float*) {
  return false;
}
}  // namespace kinect2_oracle
