// Proof by exhaustion that the multiply-and-shift pulse map (limits.cpp scaled_offset) gives the same
// tick as the 32-bit division it replaced, for every input it can get: every angle 0..180000 mdeg (the
// ramps step in mdeg, so not only whole tenths) and every span -kMaxSpanTicks..kMaxSpanTicks that
// config.h admits. Built with -O2 whatever the build type: 1.8e9 comparisons.
#include <gtest/gtest.h>

#include <cstdint>

#include "limits.h"

namespace {

// The map as it was (limits.cpp before the multiply-and-shift): round half away from zero of
// mdeg * span / 180000 by int32 division.
int32_t division_offset(uint32_t mdeg, int32_t span) {
  int32_t num = static_cast<int32_t>(mdeg) * span;
  int32_t half = static_cast<int32_t>(telearm::kMaxMdeg / 2);
  return num >= 0 ? (num + half) / static_cast<int32_t>(telearm::kMaxMdeg)
                  : -((-num + half) / static_cast<int32_t>(telearm::kMaxMdeg));
}

}  // namespace

TEST(PulseMap, ScaleIsTheCeilingOfSpanTimesTwoToThe35Over180000) {
  for (uint32_t s = 0; s <= telearm::kMaxSpanTicks; ++s) {
    const uint64_t want = ((static_cast<uint64_t>(s) << 35) + 179999u) / 180000u;
    ASSERT_EQ(telearm::pulse_scale(static_cast<uint16_t>(s)), want) << "span " << s;
  }
}

TEST(PulseMap, MultiplyShiftEqualsDivisionForEveryAngleAndSpan) {
  uint64_t checked = 0;
  for (int32_t span = 0; span <= telearm::kMaxSpanTicks; ++span) {
    const uint32_t scale = telearm::pulse_scale(static_cast<uint16_t>(span));
    uint32_t bad = 0, first_bad = 0;
    for (uint32_t mdeg = 0; mdeg <= telearm::kMaxMdeg; ++mdeg) {
      const int32_t off = telearm::scaled_offset(mdeg, scale);
      // the division is odd in span, the map negates its offset: one comparison covers +span and -span
      if (off != division_offset(mdeg, span) || -off != division_offset(mdeg, -span)) {
        if (bad++ == 0) first_bad = mdeg;
      }
    }
    checked += 2u * (telearm::kMaxMdeg + 1u);
    ASSERT_EQ(bad, 0u) << "span " << span << ": first wrong at " << first_bad << " mdeg";
  }
  EXPECT_EQ(checked, 2ull * (telearm::kMaxSpanTicks + 1u) * (telearm::kMaxMdeg + 1u));
}

TEST(PulseMap, ChannelPulsesEqualTheDivisionForEveryTenthOnEveryConfiguredChannel) {
  for (uint8_t ch = 0; ch < telearm::config::kChannels; ++ch) {
    const telearm::config::ChannelConfig& c = telearm::config::kChannelTable[ch];
    const telearm::ChannelLimits lim(c);
    const int32_t t0 = c.us_at_0 * 2, span = (c.us_at_180 - c.us_at_0) * 2;
    for (uint32_t tenths = 0; tenths <= 1800; ++tenths) {
      int32_t t = t0 + division_offset(tenths * 100u, span);
      t = t < c.min_us * 2 ? c.min_us * 2 : (t > c.max_us * 2 ? c.max_us * 2 : t);
      ASSERT_EQ(lim.pulse_ticks(tenths * 100u), t) << "channel " << int(ch) << " at " << tenths;
    }
  }
}
