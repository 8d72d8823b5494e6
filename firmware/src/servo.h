// Up to 8 servo pulses on any pins from Timer1 (AVR only).
//
// Timer1 runs free at 2 MHz (prescaler 8: 0.5 us ticks). A frame is 20 ms (40000 ticks); the attached
// channels pulse one after the other, each rising as the previous one falls. Every edge is written by
// the TIMER1_COMPA ISR, which wakes kLeadTicks early and spins on the compare flag, so edges land on
// their tick whatever other interrupt was running, as long as no code keeps interrupts off for longer
// than servo.cpp kMaxBlockCycles (75). Each event does two port stores in a fixed order
// and a pulse's rise and fall use the same store slot, so widths carry no systematic bias.
//
// The main loop publishes the next frame's schedule; the ISR takes it when it wakes for the next frame
// start (16 us before it). Frames come every 20 ms when idle; a frame published for a newly applied
// line may start sooner (start_early), but a channel never pulses twice within config::kMinPeriodUs.
#pragma once
#include <stdint.h>

#include "config.h"

namespace telearm {
namespace servo {

constexpr uint16_t kFrameTicks = config::kFrameUs * 2u;  // 40000

void init();
// Number of published schedules the ISR has taken so far (wraps).
uint8_t taken();
// Takes back the published schedule if the ISR has not taken it yet and its start is far enough
// ahead to rebuild it (true); false if not.
bool retract();
// Builds the next frame from per-channel pulse widths (ticks) and an attached bit mask, for a start
// `gap_ticks` after the current frame's start (0: the start now planned), and publishes it. A channel
// that would pulse within config::kMinPeriodUs of its previous pulse waits in a gap of its own; the frame
// never starts sooner than gap_ticks. Only call when nothing is published (after taken() changed, or
// retract() was true).
void publish(const uint16_t* ticks, uint8_t attached_mask, uint16_t gap_ticks = 0);
// A line was applied: the milliseconds from the current frame's start to the soonest start the next
// frame can still have (whole ms, at most kFrameMs: the start already planned when that is sooner).
// The caller steps the ramps by that long, publishes, then calls start_early() with it.
constexpr uint8_t kFrameMs = static_cast<uint8_t>(config::kFrameUs / 1000u);
uint8_t early_ms();
// Plans the published frame's start `ms` after the current frame's start (it was published for that
// gap), if that is sooner than planned, it is still ahead and it has not been taken; the previous frame
// ending later moves it later, to a whole ms. Returns the ms now planned (kFrameMs for the regular
// start): when it differs from `ms`, the ramps were stepped (and the delays computed) for the wrong time
// and the caller republishes.
uint8_t start_early(uint8_t ms);
// Time since init in 0.5 us ticks (wraps after 35 min) and in ms (main loop only: call it at least
// once every 35 min, it counts up from the last call).
uint32_t now_ticks();
uint32_t now_ms();

}  // namespace servo
}  // namespace telearm
