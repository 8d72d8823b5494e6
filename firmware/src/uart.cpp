#include "uart.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>
#include <util/atomic.h>

#include "config.h"

namespace telearm {
namespace uart {

namespace {
// With U2X the rate is F_CPU / (8 * (UBRR0 + 1)); UBRR0 is rounded to the nearest.
constexpr uint16_t kUbrr = static_cast<uint16_t>((config::kCpuHz / 8u + config::kBaud / 2u) / config::kBaud - 1u);
constexpr uint32_t kActualBaud = config::kCpuHz / (8u * (kUbrr + 1u));
constexpr uint32_t kErrorPermille =
    (kActualBaud > config::kBaud ? kActualBaud - config::kBaud : config::kBaud - kActualBaud) * 1000u / config::kBaud;
static_assert(kErrorPermille <= 25, "config.h kBaud: more than 2.5 % off at 16 MHz with U2X");

uint8_t tx_buf[256];  // full uint8_t range: head/tail wrap naturally
volatile uint8_t tx_head;  // written by main
volatile uint8_t tx_tail;  // written by the ISR
}  // namespace

// 256-byte rings: indices wrap in uint8_t arithmetic. The RX ring holds what arrives while the main
// loop applies a line (~12 000 cycles: 70 bytes at 1 Mbaud).
namespace rx {
uint8_t buf[256];
volatile uint8_t head;
volatile uint8_t tail;
}  // namespace rx

void init() {
  UCSR0A = _BV(U2X0);  // before UBRR0: simavr computes its byte time when UBRR0L is written
  UBRR0H = static_cast<uint8_t>(kUbrr >> 8);
  UBRR0L = static_cast<uint8_t>(kUbrr);
  UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);  // 8N1
  UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

bool rx_interrupt_off() {
  bool off = false;
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
    if (rx::head == rx::tail) {
      UCSR0B &= static_cast<uint8_t>(~_BV(RXCIE0));
      off = true;
    }
  }
  return off;
}

void rx_interrupt_on() {
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { UCSR0B |= _BV(RXCIE0); }
}

bool poll(uint8_t* byte, bool* lost) {
  const uint8_t a = UCSR0A;
  if (!(a & _BV(RXC0))) return false;
  *lost = (a & _BV(DOR0)) != 0;  // read before UDR0, as the datasheet asks
  *byte = UDR0;
  return true;
}

void write(const char* s, uint8_t n) {
  for (uint8_t i = 0; i < n; ++i) {
    uint8_t h = tx_head;
    uint8_t next = static_cast<uint8_t>(h + 1);
    while (next == tx_tail) wdt_reset();  // ring full: the ISR drains it
    tx_buf[h] = static_cast<uint8_t>(s[i]);
    tx_head = next;
    // main is the only writer of UCSR0B after init (UDRIE0 here, RXCIE0 above, with interrupts off
    // there); the ISR only clears UDRIE0, and a lost clear only costs one more empty UDRE interrupt
    UCSR0B |= _BV(UDRIE0);
  }
}

}  // namespace uart
}  // namespace telearm

using namespace telearm::uart;

ISR(USART_RX_vect) {
  uint8_t c = UDR0;
  uint8_t h = rx::head;
  uint8_t next = static_cast<uint8_t>(h + 1);
  if (next == rx::tail) {
    // Ring full: c is lost. Mark the gap where it is, in the ring itself: the newest byte kept becomes
    // 0, the controller's spoil input (main.cpp spoil_line), so the line the gap falls in answers ERR
    // SYNTAX at its own LF instead of its two sides joining into a line the host never sent. Safe
    // without a lock: the ring is full, so buf[h - 1] is the last byte main will read (it reads at
    // tail = h + 1) and main cannot be part way through reading it. A gap that goes on rewrites the same
    // 0; a later gap marks its own newest byte. If that byte was an LF, the line it ended is spoiled
    // too (one ERR SYNTAX for both): a lost line, never a wrong one.
    rx::buf[static_cast<uint8_t>(h - 1)] = 0;
    return;
  }
  rx::buf[h] = c;
  rx::head = next;
}

ISR(USART_UDRE_vect) {
  uint8_t t = tx_tail;
  if (t == tx_head) {
    UCSR0B &= static_cast<uint8_t>(~_BV(UDRIE0));
    return;
  }
  UDR0 = tx_buf[t];
  tx_tail = static_cast<uint8_t>(t + 1);
}
