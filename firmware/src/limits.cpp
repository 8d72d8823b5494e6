#include "limits.h"

namespace telearm {

constexpr config::ChannelConfig config::Channels::kChannelTable[config::kChannels];

namespace {
// Angle (mdeg, may be out of 0..180000) at which the linear map reaches `ticks`, rounded toward `up`.
int32_t angle_at(int16_t t0, int16_t span, int32_t ticks, bool up) {
  int32_t num = (ticks - t0) * static_cast<int32_t>(kMaxMdeg);
  int32_t q = num / span;
  int32_t r = num % span;
  if (r != 0) {
    // C++ division truncates toward zero; step to the ceiling or floor as asked.
    bool positive = (num < 0) == (span < 0);
    if (up && positive) ++q;
    if (!up && !positive) --q;
  }
  return q;
}
int32_t clamp32(int32_t v, int32_t lo, int32_t hi) { return v < lo ? lo : (v > hi ? hi : v); }
}  // namespace

uint32_t pulse_scale(uint16_t span_ticks) {
  // span * 2^35 / 180000 = span * 2^30 / 5625; span < 5625, so the quotient's integer part before the
  // 30 shifts is 0 and the remainder starts at span.
  uint32_t q = 0;
  uint16_t r = span_ticks;
  for (uint8_t i = 0; i < 30; ++i) {
    r = static_cast<uint16_t>(r << 1);
    q <<= 1;
    if (r >= 5625u) {
      r = static_cast<uint16_t>(r - 5625u);
      q |= 1u;
    }
  }
  return r != 0 ? q + 1u : q;
}

ChannelLimits::ChannelLimits(const config::ChannelConfig& c)
    : t0_(static_cast<int16_t>(c.us_at_0 * kTicksPerUs)),
      span_(static_cast<int16_t>((c.us_at_180 - c.us_at_0) * kTicksPerUs)),
      tmin_(static_cast<uint16_t>(c.min_us * kTicksPerUs)),
      tmax_(static_cast<uint16_t>(c.max_us * kTicksPerUs)) {
  scale_ = pulse_scale(static_cast<uint16_t>(span_ < 0 ? -span_ : span_));
  if (span_ == 0) {
    lo_ = 0;
    hi_ = kMaxMdeg;
  } else {
    int32_t a = angle_at(t0_, span_, tmin_, span_ > 0);
    int32_t b = angle_at(t0_, span_, tmax_, span_ < 0);
    int32_t lo = span_ > 0 ? a : b;
    int32_t hi = span_ > 0 ? b : a;
    lo_ = static_cast<uint32_t>(clamp32(lo, 0, static_cast<int32_t>(kMaxMdeg)));
    hi_ = static_cast<uint32_t>(clamp32(hi, 0, static_cast<int32_t>(kMaxMdeg)));
    if (lo_ > hi_) lo_ = hi_;  // limits that no angle reaches: pin the target at one end
  }
  lo_tenths_ = static_cast<uint16_t>((lo_ + 99u) / 100u);
  hi_tenths_ = static_cast<uint16_t>(hi_ / 100u);
}


}  // namespace telearm
