// telearm-fw: the servo controller of docs/protocol.md on an ATmega328P at 16 MHz.
// The main loop moves bytes from the UART ring into the controller and hands each frame's pulse
// widths to the servo timer; all timing-critical work is in the Timer1 and USART interrupts.
#include <avr/interrupt.h>
#include <avr/io.h>

#include "config.h"
#include "controller.h"
#include "hw_watchdog.h"
#include "servo.h"
#include "uart.h"

using namespace telearm;

namespace {

void write_reply(void*, const char* s, uint8_t n) { uart::write(s, n); }

Controller controller(&write_reply, nullptr);

void publish() {
  uint16_t ticks[config::kChannels];
  controller.next_pulses(ticks);
  servo::publish(ticks, controller.attached_mask());
}

// Steps the ramps for a next frame `ms` after the one on the pins, maps them and publishes it.
void publish_for(uint8_t ms) {
  uint16_t ticks[config::kChannels];
  controller.recompute(ms, ticks);
  servo::publish(ticks, controller.attached_mask(), static_cast<uint16_t>(ms * 2000u));
}

// A line changed the outputs after the frame on the pins was taken: the next one starts early.
bool early_pending = false;

// Steps the ramps for a next frame that starts as soon as allowed, publishes it and brings it in.
void publish_early() {
  const uint8_t ms = servo::early_ms();
  publish_for(ms);
  const uint8_t planned = servo::start_early(ms);
  // The frame starts later than the ramps were stepped for (the frame before it ends late, or the
  // timer took the plan first): step them again (jumps and ramps at rest do not care how long a frame
  // is). A later start than the delays were built for only spaces the pulses more.
  if (planned != ms && controller.ramping() && servo::retract()) {
    publish_for(planned);
    servo::start_early(planned);
  }
}

// A line changed the outputs and the frame has not been rebuilt for them yet: the main loop does that
// once it has read every byte waiting (a stream of lines faster than frames rebuilds once for the last
// of them, not once a line), or the "taken" branch does it with the next frame.
bool rebuild_pending = false;

void outputs_changed() { rebuild_pending = true; }

// Rebuild the published frame if the timer has not taken it yet, and start it early. If it has, the
// "taken" branch of the main loop does so with the frame after it.
void rebuild() {
  rebuild_pending = false;
  if (servo::retract()) {
    publish_early();
  } else {
    early_pending = true;
  }
}

// The busy pin, as a compile-time port (sbi/cbi: single instructions, safe against the servo ISR's
// read-modify-write of the same port).
inline void busy(bool on) {
  if (!config::kBusyPinEnabled) return;
  constexpr uint8_t m = static_cast<uint8_t>(1u << config::kBusyBit);
  if (config::kBusyPort == 'B') {
    if (on) PORTB |= m; else PORTB &= static_cast<uint8_t>(~m);
  } else if (config::kBusyPort == 'C') {
    if (on) PORTC |= m; else PORTC &= static_cast<uint8_t>(~m);
  } else {
    if (on) PORTD |= m; else PORTD &= static_cast<uint8_t>(~m);
  }
}

void busy_pin_init() {
  if (!config::kBusyPinEnabled) return;
  constexpr uint8_t m = static_cast<uint8_t>(1u << config::kBusyBit);
  if (config::kBusyPort == 'B') DDRB |= m;
  else if (config::kBusyPort == 'C') DDRC |= m;
  else DDRD |= m;
}

// Bytes were lost (a data overrun seen by poll): spoil the current line (ERR SYNTAX at its LF) rather
// than act on part of it. A full RX ring marks its gap with the same 0 byte itself (uart.cpp).
void spoil_line() { controller.feed(0, 0); }

// One received byte into the controller, the busy pin high while it is parsed/applied.
inline void byte_in(uint8_t c) {
#if defined(TELEARM_TEST_HANG) && TELEARM_TEST_HANG
  // Test build only (build/telearm-fw-hang.elf): BEL hangs the main loop, with interrupts still
  // running, so the simavr tests can see the hardware watchdog reset a hung program.
  if (c == 0x07) for (;;) {}
#endif
  busy(true);
  uint32_t now = c == '\n' ? servo::now_ms() : 0;  // the controller reads the clock only at LF
  if (controller.feed(c, now)) outputs_changed();
  busy(false);
}

}  // namespace

int main() {
  hw_watchdog::start();
  busy_pin_init();
  uart::init();
  servo::init();  // all channels detached: no pulses until their first valid move
  publish();
  sei();
  uint8_t seen = servo::taken();
  for (;;) {
    hw_watchdog::kick();
    uint8_t taken = servo::taken();
    if (taken != seen) {
      // The frame holding next() is on the pins now: step the ramps and publish the frame after it.
      seen = taken;
      controller.advance();
      if (controller.poll(servo::now_ms())) controller.recompute();  // command watchdog: hold or detach
      if (early_pending || rebuild_pending) {
        early_pending = false;
        rebuild_pending = false;
        publish_early();
      } else {
        publish();
      }
    }
    // Drain up to kDrain received bytes before the frame and the watchdogs are looked at again: those
    // looks cost calls, and at 1 Mbaud a byte is 160 cycles. kDrain bytes and a line's LF take under a
    // ms, well inside the 15 ms before a taken frame's successor is due (and the 250 ms hardware watchdog).
    constexpr uint8_t kDrain = 64;
    uint8_t k = 0;
    for (; k < kDrain; ++k) {
      uint8_t c;
      if (!uart::read(&c)) break;
      byte_in(c);
    }
    if (k == kDrain) continue;
    if (rebuild_pending) {  // every byte waiting is read: now the frame, as part of the line's work
      busy(true);
      rebuild();
      busy(false);
      continue;
    }
    if (!uart::rx_interrupt_off()) continue;
    // The ring is empty: read the UART directly for a while (uart.h: a third of a 1 Mbaud byte saved),
    // until kDrain bytes, kPollSpins looks without a byte (~100 us) or an LF, which turns the interrupt
    // back on first so that the ring takes what arrives during its work.
    constexpr uint8_t kPollSpins = 200;
    uint8_t n = 0;
    for (uint8_t spins = 0; spins < kPollSpins && n < kDrain;) {
      uint8_t c;
      bool lost;
      if (!uart::poll(&c, &lost)) {
        ++spins;
        continue;
      }
      ++n;
      if (lost) spoil_line();
      if (c == '\n') {
        uart::rx_interrupt_on();
        byte_in(c);
        break;
      }
      byte_in(c);
    }
    uart::rx_interrupt_on();
  }
}
