// Interrupt-driven USART0 with RX/TX ring buffers (AVR only). config.h kBaud with U2X: 115200
// (UBRR0 = 16: 117647 baud, +2.1 %, against -3.5 % without U2X), or 1000000 / 500000 (exact).
#pragma once
#include <stdint.h>

namespace telearm {
namespace uart {

void init();
// Next received byte, if any.
bool read(uint8_t* byte);
// True (once) if the RX ring overflowed and bytes were lost since the last call.
bool take_overflow();
// Queue bytes for sending; waits (kicking the hardware watchdog) only while the TX ring is full.
void write(const char* s, uint8_t n);

}  // namespace uart
}  // namespace telearm
