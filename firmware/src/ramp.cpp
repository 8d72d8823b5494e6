#include "ramp.h"

namespace telearm {

uint32_t Ramp::step(uint32_t from, uint8_t ms) const {
  if (speed == 0) return target;
  // speed <= 1000 (the protocol's maximum) and ms <= 20, so a step (<= 20000 mdeg) is a 16-bit product
  const uint16_t d = static_cast<uint16_t>(speed * ms);
  if (from < target) return target - from > d ? from + d : target;
  return from - target > d ? from - d : target;
}

}  // namespace telearm
