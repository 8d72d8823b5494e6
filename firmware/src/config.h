// telearm-fw configuration: the one file a robot builder edits.
// Plain C++ (no AVR headers): the host unit tests and the fuzz target include it too.
#pragma once
#include <stdint.h>

namespace telearm {
namespace config {

// Protocol version of docs/protocol.md that this firmware speaks ("VER telearm-fw 1 8").
constexpr uint8_t kProtocolVersion = 1;

constexpr uint32_t kCpuHz = 16000000UL;  // ATmega328P on an Uno / Nano
// UART baud (docs/protocol.md "Link": 115200 by default). Build with -DTELEARM_BAUD=1000000 (or 500000,
// 250000) for a faster link: with U2X those are exact at 16 MHz (UBRR0 = 1, 3, 7), 115200 is +2.1 %
// (UBRR0 = 16). uart.cpp refuses a rate whose error is above 2.5 %.
#ifdef TELEARM_BAUD
constexpr uint32_t kBaud = TELEARM_BAUD;
#else
constexpr uint32_t kBaud = 115200UL;
#endif

// What the command watchdog does when it expires: go limp (the default: a host that died must not leave the
// servos driven), or keep the last pulses (TELEARM_TIMEOUT_HOLD, for a robot whose arms must not drop).
// TELEARM_TIMEOUT_DETACH is still accepted and changes nothing.
enum class TimeoutAction : uint8_t { Hold, Detach };
#if defined(TELEARM_TIMEOUT_HOLD) && TELEARM_TIMEOUT_HOLD
constexpr TimeoutAction kTimeoutAction = TimeoutAction::Hold;
#else
constexpr TimeoutAction kTimeoutAction = TimeoutAction::Detach;
#endif
// Command watchdog at power-up in ms (0: off until the host sends <W,millis>).
constexpr uint16_t kDefaultWatchdogMs = 0;

// One servo channel. Pins are given as AVR port letter + bit (Arduino Uno/Nano D2 = PD2 ... D9 = PB1).
// The map is linear: 0.0 deg -> us_at_0, 180.0 deg -> us_at_180 (docs/protocol.md "Units and mapping").
// min_us/max_us are the hard limits: every pulse is clamped into them, and so is every target angle.
// rest_tenths is the position the ramp starts from at the first move after power-up (the servo is
// detached, so its real position is unknown).
struct ChannelConfig {
  uint8_t id;           // protocol id, 0..99
  char port;            // 'B', 'C' or 'D'
  uint8_t bit;          // 0..7
  uint16_t us_at_0;     // pulse width at 0.0 deg
  uint16_t us_at_180;   // pulse width at 180.0 deg
  uint16_t min_us;      // hard limits
  uint16_t max_us;
  uint16_t rest_tenths; // 0..1800
};

constexpr uint8_t kChannels = 8;
// A static member so that there is one copy of it in the image (limits.cpp defines it): a namespace-scope
// constexpr array has one per translation unit that indexes it at run time, each in RAM on the AVR.
struct Channels {
  static constexpr ChannelConfig kChannelTable[kChannels] = {
      //id port bit  0deg  180deg  min   max   rest
      {1, 'D', 2, 500, 2500, 500, 2500, 900},  // Arduino D2
      {2, 'D', 3, 500, 2500, 500, 2500, 900},  // D3
      {3, 'D', 4, 500, 2500, 500, 2500, 900},  // D4
      {4, 'D', 5, 500, 2500, 500, 2500, 900},  // D5
      {5, 'D', 6, 500, 2500, 500, 2500, 900},  // D6
      {6, 'D', 7, 500, 2500, 500, 2500, 900},  // D7
      {7, 'B', 0, 500, 2500, 500, 2500, 900},  // D8
      {8, 'B', 1, 500, 2500, 500, 2500, 900},  // D9
  };
};
static constexpr const ChannelConfig (&kChannelTable)[kChannels] = Channels::kChannelTable;

// A pin that is high while the firmware parses/applies received bytes (Arduino D13, the Uno's LED):
// an activity light, and the probe bench/firmware.py uses to count parse cycles in simavr.
constexpr bool kBusyPinEnabled = true;
constexpr char kBusyPort = 'B';
constexpr uint8_t kBusyBit = 5;

// Hardware (AVR) watchdog: resets a hung program. Servos come back detached after such a reset.
constexpr uint16_t kHardwareWatchdogMs = 250;  // one of 15, 30, 60, 120, 250, 500, 1000, 2000

// The servo frame: docs/protocol.md "a 20 ms servo frame": the period while no line arrives.
constexpr uint16_t kFrameUs = 20000;
// A frame for a newly applied line starts as soon as the firmware has it ready instead of at the next
// 20 ms tick, but never so soon that a channel pulses twice within kMinPeriodUs. 15 ms: analog servos
// "are typically limited to a max of about 15 ms refreshes. Any faster and the amplifier circuit never
// reduces its current draw" (Xtreme Power Systems X24 manual, "Servos - Frame rate"); most digital
// servos take 5 ms frames (same source): build with -DTELEARM_MIN_PERIOD_US=5000 for those, or 20000
// for strict 50 Hz (then lines never start a frame early).
#ifdef TELEARM_MIN_PERIOD_US
constexpr uint16_t kMinPeriodUs = TELEARM_MIN_PERIOD_US;
#else
constexpr uint16_t kMinPeriodUs = 15000;
#endif
static_assert(kMinPeriodUs >= 3000 && kMinPeriodUs <= kFrameUs,
              "config.h kMinPeriodUs: 3 ms (a 2.5 ms pulse and its tail) to the 20 ms frame");

// Compile-time sanity of the table: 8 pulses of at most 2500 us fit one 20 ms frame, and the map's
// span |us_at_180 - us_at_0| is at most 2500 us (limits.h kMaxSpanTicks: the range over which the
// multiply-and-shift pulse map is proven exact), both ends at most 5000 us.
constexpr uint16_t span_us(const ChannelConfig& c) {
  return static_cast<uint16_t>(c.us_at_180 > c.us_at_0 ? c.us_at_180 - c.us_at_0 : c.us_at_0 - c.us_at_180);
}
constexpr bool table_ok(uint8_t i = 0) {
  return i >= kChannels ||
         (kChannelTable[i].id <= 99 && kChannelTable[i].min_us >= 200 && kChannelTable[i].max_us <= 2500 &&
          kChannelTable[i].min_us <= kChannelTable[i].max_us && kChannelTable[i].rest_tenths <= 1800 &&
          kChannelTable[i].bit <= 7 && kChannelTable[i].us_at_0 <= 5000 && kChannelTable[i].us_at_180 <= 5000 &&
          span_us(kChannelTable[i]) <= 2500 && table_ok(static_cast<uint8_t>(i + 1)));
}
static_assert(table_ok(), "config.h: bad channel table (ids 0..99, 200 <= min_us <= max_us <= 2500, "
                          "us_at_0/us_at_180 <= 5000, |us_at_180 - us_at_0| <= 2500)");

}  // namespace config
}  // namespace telearm
