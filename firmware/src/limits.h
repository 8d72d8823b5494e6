// Angle -> pulse mapping and the per-channel hard limits. Portable C++ (no AVR headers).
// Angles are in millidegrees (0..180000), pulses in timer ticks of 0.5 us (Timer1, prescaler 8, 16 MHz).
#pragma once
#include <stdint.h>

#include "config.h"

namespace telearm {

constexpr uint32_t kMaxMdeg = 180000;
constexpr uint8_t kTicksPerUs = 2;
// Largest |ticks(180 deg) - ticks(0 deg)| a channel may have (config.h checks the table against it):
// the multiply-and-shift map below is proven exact (tests/test_pulse_map.cpp) for every span up to it.
constexpr uint16_t kMaxSpanTicks = 5000;

// The pulse map's scale factor for a span of `span_ticks` (0..kMaxSpanTicks):
// ceil(span_ticks * 2^35 / 180000), by shift-and-subtract in 32 bits (180000 = 2^5 * 5625).
uint32_t pulse_scale(uint16_t span_ticks);
// round(mdeg * span_ticks / 180000), halves up, for mdeg 0..180000, as (mdeg * scale + 2^34) >> 35
// with scale = pulse_scale(span_ticks). Exact because scale/2^35 exceeds span/180000 by less than
// 2^-35, so the product is off by less than 180000 / 2^35 < 1/180000, the smallest distance of the
// true quotient's fraction below the next integer: the floor never changes. Two 16x16 multiplies
// instead of a 32-bit division (libgcc's __divmodsi4).
inline uint16_t scaled_offset(uint32_t mdeg, uint32_t scale);

class ChannelLimits {
 public:
  ChannelLimits() = default;
  explicit ChannelLimits(const config::ChannelConfig& c);

  // Linear map 0 deg -> us_at_0, 180 deg -> us_at_180, rounded to the nearest tick, then clamped
  // into [min_us, max_us].
  uint16_t pulse_ticks(uint32_t mdeg) const {  // inline: 8 of them at every line
    if (mdeg > kMaxMdeg) mdeg = kMaxMdeg;
    // rounded half away from zero, as round(mdeg * |span| / 180000) with the sign of span
    const int16_t off = static_cast<int16_t>(scaled_offset(mdeg, scale_));
    int16_t t = static_cast<int16_t>(span_ < 0 ? t0_ - off : t0_ + off);
    if (t < static_cast<int16_t>(tmin_)) t = static_cast<int16_t>(tmin_);
    if (t > static_cast<int16_t>(tmax_)) t = static_cast<int16_t>(tmax_);
    return static_cast<uint16_t>(t);
  }
  // The target angle range whose pulses lie inside the hard limits.
  uint32_t clamp_mdeg(uint32_t mdeg) const { return mdeg < lo_ ? lo_ : (mdeg > hi_ ? hi_ : mdeg); }
  // clamp_mdeg(tenths * 100) for tenths 0..1800, compared in 16 bits (a line's moves come in tenths):
  // tenths * 100 < lo_ exactly when tenths < ceil(lo_ / 100), and > hi_ when tenths > floor(hi_ / 100).
  uint32_t clamp_tenths(uint16_t tenths) const {
    if (tenths < lo_tenths_) return lo_;
    if (tenths > hi_tenths_) return hi_;
    return static_cast<uint32_t>(static_cast<uint16_t>(tenths * 25u)) << 2;  // * 100, in 16 bits first
  }
  uint32_t lo_mdeg() const { return lo_; }
  uint32_t hi_mdeg() const { return hi_; }

 private:
  // No default member initializers: the controller builds every channel's limits from config.h, and
  // defaults here would cost the AVR a copy of them in RAM (.data).
  int16_t t0_;
  int16_t span_;  // ticks(180 deg) - ticks(0 deg)
  uint32_t scale_;  // pulse_scale(|span_|)
  uint16_t tmin_;
  uint16_t tmax_;
  uint32_t lo_;
  uint32_t hi_;
  uint16_t lo_tenths_;  // ceil(lo_ / 100)
  uint16_t hi_tenths_;  // floor(hi_ / 100)
};

// 16 x 16 -> 32: the AVR's MUL-based __umulhisi3, not a 32 x 32 __mulsi3.
inline uint32_t mul16(uint16_t a, uint16_t b) {
#if defined(__AVR__)
  // An empty asm pins both to 16-bit registers: avr-gcc 5.4 otherwise folds a truncated 32-bit operand
  // back into a 32 x 32 __mulsi3 (the profile showed two a pulse).
  asm("" : "+r"(a), "+r"(b));
#endif
  return static_cast<uint32_t>(a) * static_cast<uint32_t>(b);
}

inline uint16_t scaled_offset(uint32_t mdeg, uint32_t scale) {
  // mdeg * scale < 2^48: split mdeg = mh * 2^16 + ml (mh <= 2) and scale = sh * 2^16 + sl, and keep
  // only what survives the shift: (ml*sl >> 16) + ml*sh + mh*scale is (mdeg*scale) >> 16 exactly
  // (< 2^32), then + 2^18 (the half) and >> 19 (the high half-word, then 3 more bits).
  const uint16_t ml = static_cast<uint16_t>(mdeg);
  const uint8_t mh = static_cast<uint8_t>(mdeg >> 16);
  const uint16_t sl = static_cast<uint16_t>(scale);
  const uint16_t sh = static_cast<uint16_t>(scale >> 16);
  uint32_t a = mul16(ml, sh) + static_cast<uint16_t>(mul16(ml, sl) >> 16);
  if (mh & 1u) a += scale;
  if (mh & 2u) a += scale << 1;
  const uint16_t hi = static_cast<uint16_t>((a + (1ul << 18)) >> 16);
  return static_cast<uint16_t>(hi >> 3);
}

}  // namespace telearm
