// Interrupt-driven USART0 with RX/TX ring buffers (AVR only). config.h kBaud with U2X: 115200
// (UBRR0 = 16: 117647 baud, +2.1 %, against -3.5 % without U2X), or 1000000 / 500000 (exact).
#pragma once
#include <stdint.h>

namespace telearm {
namespace uart {

void init();

// The RX ring (uart.cpp), here so that read() inlines into the main loop: at 1 Mbaud a
// byte is 160 cycles, and a call costs a tenth of that.
namespace rx {
extern uint8_t buf[256];
extern volatile uint8_t head;  // written by the ISR
extern volatile uint8_t tail;  // written by main
}  // namespace rx

// Next received byte, if any. A 0 marks bytes lost to a full ring (uart.cpp): it spoils the line.
inline bool read(uint8_t* byte) {
  const uint8_t t = rx::tail;
  if (t == rx::head) return false;
  *byte = rx::buf[t];
  rx::tail = static_cast<uint8_t>(t + 1);
  return true;
}
// Polling instead of the RX interrupt: while the main loop has nothing long to do it reads UDR0 itself
// (about 10 cycles a byte against the interrupt's 57, which at 1 Mbaud is a third of a byte's time), and
// it switches the interrupt back on before anything long (a line's LF, a frame), so that the ring
// takes the bytes that arrive meanwhile. Only switch it off while the ring is empty: the order stays.
// rx_interrupt_off() returns false (and leaves it on) when the ring holds bytes.
bool rx_interrupt_off();
void rx_interrupt_on();
// The next byte straight from the UART when the RX interrupt is off. *lost: bytes were lost before it
// (a data overrun).
bool poll(uint8_t* byte, bool* lost);

// Queue bytes for sending; waits (kicking the hardware watchdog) only while the TX ring is full.
void write(const char* s, uint8_t n);

}  // namespace uart
}  // namespace telearm
