// The controller's logic: parser + per-channel ramps and limits + command watchdog + replies.
// Portable C++ (no AVR headers): main.cpp drives it on the ATmega328P, the host tests and the
// fuzz target drive it directly.
#pragma once
#include <stdint.h>

#include "config.h"
#include "limits.h"
#include "protocol.h"
#include "ramp.h"
#include "watchdog.h"

namespace telearm {

class Controller {
 public:
  using WriteFn = void (*)(void* ctx, const char* s, uint8_t n);  // one whole reply/event line

  Controller(WriteFn write, void* ctx);

  // One received byte at time now_ms. Returns true when the servo outputs (targets, speeds,
  // attach state) changed: the caller then calls recompute() and republishes the next frame.
  // Inline: most bytes end here after the parser's one call.
  bool feed(uint8_t byte, uint32_t now_ms) {
    const Parser::Result r = parser_.feed(byte);
    return r != Parser::Result::Pending && line_end(r, now_ms);
  }
  // Command watchdog; true when it fired and changed the outputs (EVT TIMEOUT has been written).
  bool poll(uint32_t now_ms);

  // The frame holding next() went out on the pins.
  void advance();
  // Outputs changed before next() went out; the next frame starts `ms` after the one on the pins.
  void recompute(uint8_t ms = kFrameMs);
  // recompute(ms) and the next frame's pulse widths (ticks[ch], 0 for a detached channel) in one pass
  // over the channels: the work of a line's frame rebuild.
  void recompute(uint8_t ms, uint16_t* ticks);
  // The next frame's pulse widths, 0 for a detached channel (no pulse, no map).
  void next_pulses(uint16_t* ticks) const;

  static constexpr uint8_t channels() { return config::kChannels; }
  bool attached(uint8_t ch) const { return (attached_ >> ch) & 1u; }
  uint8_t attached_mask() const { return attached_; }  // bit ch: channel ch is attached
  // Some attached channel's next position depends on how long the next frame is (a ramp on its way).
  bool ramping() const {
    for (uint8_t i = 0; i < config::kChannels; ++i)
      if (attached(i) && ch_[i].ramp.speed != 0 && ch_[i].ramp.base != ch_[i].ramp.target) return true;
    return false;
  }
  // Pulse width of the next frame in 0.5 us ticks.
  uint16_t next_pulse_ticks(uint8_t ch) const { return ch_[ch].limits.pulse_ticks(ch_[ch].ramp.next); }
  const Ramp& ramp(uint8_t ch) const { return ch_[ch].ramp; }
  const ChannelLimits& limits(uint8_t ch) const { return ch_[ch].limits; }
  uint8_t id(uint8_t ch) const { return ids_[ch]; }
  const CommandWatchdog& watchdog() const { return watchdog_; }
  const Parser& parser() const { return parser_; }

 private:
  bool line_end(Parser::Result r, uint32_t now_ms);
  void apply(uint32_t now_ms);
  void reply_pos();
  void reply_ver();
  void reply_ok(uint8_t n);
  void reply_err(Error e);
  void timeout_action();

  WriteFn write_;
  void* ctx_;
  uint8_t ids_[config::kChannels];
  Parser parser_;
  // A channel's ramp and limits side by side: a line's move and the frame rebuild index one array, not two.
  struct Channel {
    Ramp ramp;
    ChannelLimits limits;
  };
  Channel ch_[config::kChannels];
  uint8_t attached_ = 0;  // bit per channel
  CommandWatchdog watchdog_;
};

}  // namespace telearm
