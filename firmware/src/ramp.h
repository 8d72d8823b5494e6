// Per-channel speed ramp toward a target, stepped once per 20 ms servo frame. Portable C++.
// Fixed point: positions in millidegrees, so a speed of s deg/s is exactly s * 20 mdeg per frame.
#pragma once
#include <stdint.h>

#include "config.h"

namespace telearm {

constexpr uint32_t kMdegPerFramePerDegPerS = config::kFrameUs / 1000u;  // 20 ms * 1 deg/s = 20 mdeg
constexpr uint8_t kFrameMs = static_cast<uint8_t>(kMdegPerFramePerDegPerS);

struct Ramp {
  uint32_t base = 0;    // position output in the frame now on the pins
  uint32_t next = 0;    // position for the frame after it
  uint32_t target = 0;  // where the ramp is going
  uint16_t speed = 0;   // deg/s; 0 = jump

  // Position `ms` milliseconds (one 20 ms frame by default) after `from`: s deg/s is s mdeg a ms.
  uint32_t step(uint32_t from, uint8_t ms = kFrameMs) const {  // inline: 8 of them a frame and a line
    if (speed == 0) return target;
    // speed <= 1000 (the protocol's maximum) and ms <= 20, so a step (<= 20000 mdeg) is a 16-bit product
    const uint16_t d = static_cast<uint16_t>(speed * ms);
    if (from < target) return target - from > d ? from + d : target;
    return from - target > d ? from - d : target;
  }
  // The frame that held `next` went out: move on by one frame.
  void advance() {
    base = next;
    next = step(base);
  }
  // Target or speed changed before `next` went out: recompute it from `base`, for a next frame that
  // starts `ms` after the one now on the pins (sooner than 20 ms when a line starts it early).
  void recompute(uint8_t ms = kFrameMs) { next = step(base, ms); }
  // Stop at the position of the next frame: right whether or not that frame has already been
  // taken by the servo timer (then advance() keeps it there; else recompute() gives it again).
  void hold() { target = next; }
  bool moving() const { return base != target || next != target; }
};

}  // namespace telearm
