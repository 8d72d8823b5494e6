#include "servo.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

namespace telearm {
namespace servo {

namespace {

constexpr uint16_t kLeadTicks = 32;   // wake 16 us before an edge
// What the lead buys, in cycles (16 a us). The ISR spins on the compare flag only if it reads TCNT1 at
// least 2 ticks (16 cycles) before the edge, and it reads it at most 153 cycles after its vector (the
// frame-start event, which also takes the published frame; measured in simavr, about 126 for the
// others). Before the vector: 4 cycles of its own interrupt response, and after whatever had interrupts
// off, one more instruction (up to 4 cycles) and, for an ISR, that ISR's own 4-cycle response. So when
// no other code keeps interrupts off for more than kMaxBlockCycles, every edge is written by the spin,
// 3..6 cycles after its tick's compare flag (the spin samples the flag every 2 or 3 cycles): a pulse
// width is its ticks to within 3 cycles (0.19 us), whatever a UART byte or reply was doing. The longest
// stretches measured in simavr (tests/firmware/test_fw_edge_jitter.py): USART RX ISR 59, UDRE ISR 55,
// start_early() 61, retract() 35.
constexpr uint16_t kMaxBlockCycles = kLeadTicks * 8u - 16u - 153u - 4u - 4u - 4u;  // 75
static_assert(kMaxBlockCycles == 75, "docs and tests quote 75 cycles");
constexpr uint16_t kTailTicks = 100;  // at least 50 us between the last fall and the next frame
constexpr uint16_t kSplitTicks = 32;  // a delayed rise comes at least 16 us after the fall before it

struct Event {
  uint16_t at;  // ticks from frame start
  uint8_t pa;  // data-space address of a port (all below 0x100): one byte, not a pointer's two
  uint8_t a_and, a_or;
  uint8_t pb;
  uint8_t b_and, b_or;
};

constexpr uint16_t kNoRise = 0xFFFF;
// plus one tick: an edge lands up to ~4 cycles after its tick (the ISR's spin on the compare flag)
constexpr uint16_t kMinPeriodTicks = static_cast<uint16_t>(config::kMinPeriodUs * 2u + 1u);
// From the moment main takes back a frame to rebuild it (or to start it early) to that frame's start:
// stepping the ramps and publishing twice (~5 000 cycles = 2 500 ticks, bench/firmware.py) plus the
// ISR's lead, with room for the interrupts that land in it.
constexpr uint16_t kEarlyBudgetTicks = 3200;

struct Schedule {
  uint8_t n;          // events, >= 1 (event 0 is the frame start)
  uint8_t mask;       // the attached channels it was built for: the events' ports and store slots
  uint8_t delayed;    // the channels whose rise is an event of its own (not the previous fall's)
  bool built;         // publish() has filled ev[] for `mask` and `delayed`
  uint16_t length;    // frame length in ticks when nothing comes sooner (the idle period, or longer)
  uint16_t min_after; // least ticks from the start of the frame before it (the active one when this
                      // was built): its per-channel delays keep every channel kMinPeriodTicks apart
                      // for that gap or a longer one, and it is past that frame's end
  uint16_t rise[config::kChannels];  // each channel's rise from frame start, kNoRise when it is idle
  uint8_t slot_b;                    // bit per channel: it rises in an event's second store (6 cycles on)
  Event ev[2 * config::kChannels + 1];  // a rise and a fall a channel at most, and the frame start
};

// Target of the stores an event does not need: GPIOR0, a general purpose I/O register no code uses (and
// an address below 0x100 like the ports).
constexpr uint8_t kDummyPort = 0x3E;
static_assert(_SFR_MEM_ADDR(GPIOR0) == kDummyPort, "GPIOR0 moved");
inline uint8_t addr(volatile uint8_t* p) { return static_cast<uint8_t>(reinterpret_cast<uintptr_t>(p)); }
inline volatile uint8_t* reg(uint8_t a) { return reinterpret_cast<volatile uint8_t*>(static_cast<uintptr_t>(a)); }
Schedule sched[2];
Schedule* volatile active = &sched[0];
volatile bool ready;
volatile uint8_t taken_count;

// ISR state
volatile uint8_t idx;          // event of `active` to do next
volatile uint16_t next_at;     // its absolute timer time
volatile uint16_t last_at;     // absolute timer time of the event done last
volatile uint16_t frame_start; // absolute timer time of the current frame's start
volatile uint16_t gap;         // ticks from the current frame's start to the next one's
volatile uint32_t ticks_at_frame;

volatile uint8_t* port_reg(char p) { return p == 'B' ? &PORTB : (p == 'C' ? &PORTC : &PORTD); }
volatile uint8_t* ddr_reg(char p) { return p == 'B' ? &DDRB : (p == 'C' ? &DDRC : &DDRD); }

void set_none(Event& e, bool slot_b) {
  if (slot_b) {
    e.pb = kDummyPort;
    e.b_and = 0xFF;
    e.b_or = 0;
  } else {
    e.pa = kDummyPort;
    e.a_and = 0xFF;
    e.a_or = 0;
  }
}

// Each channel's port register and bit mask, looked up once in init(): publish() runs at every line.
uint8_t ch_port[config::kChannels];
uint8_t ch_mask[config::kChannels];

void set_edge(Event& e, bool slot_b, uint8_t ch, bool rise) {
  const uint8_t p = ch_port[ch];
  const uint8_t m = ch_mask[ch];
  const uint8_t a = rise ? 0xFF : static_cast<uint8_t>(~m);
  const uint8_t o = rise ? m : 0;
  if (slot_b) {
    e.pb = p;
    e.b_and = a;
    e.b_or = o;
  } else {
    e.pa = p;
    e.a_and = a;
    e.a_or = o;
  }
}

}  // namespace

void init() {
  for (uint8_t i = 0; i < config::kChannels; ++i) {
    const config::ChannelConfig& c = config::kChannelTable[i];
    uint8_t m = static_cast<uint8_t>(1u << c.bit);
    ch_port[i] = addr(port_reg(c.port));
    ch_mask[i] = m;
    *port_reg(c.port) &= static_cast<uint8_t>(~m);
    *ddr_reg(c.port) |= m;
  }
  Schedule& s = sched[0];
  s.n = 1;
  s.mask = 0;
  s.delayed = 0;
  s.built = true;
  sched[1].built = false;
  s.length = kFrameTicks;
  s.min_after = 0;
  s.slot_b = 0;
  for (uint8_t ch = 0; ch < config::kChannels; ++ch) s.rise[ch] = kNoRise;
  s.ev[0].at = 0;
  set_none(s.ev[0], false);
  set_none(s.ev[0], true);
  active = &sched[0];
  ready = false;
  idx = 0;
  gap = 1000;  // the ticks from init to the first frame start
  ticks_at_frame = 0;
  TCCR1A = 0;
  TCCR1B = 0;
  TCNT1 = 0;
  frame_start = 0;
  last_at = 0;
  next_at = 1000;  // first frame 0.5 ms after init
  OCR1A = static_cast<uint16_t>(next_at - kLeadTicks);
  TIFR1 = _BV(OCF1A);
  TIMSK1 = _BV(OCIE1A);
  TCCR1B = _BV(CS11);  // normal mode, clk/8
}

uint8_t taken() { return taken_count; }

bool retract() {
  bool was;
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
    // Too close to its start, main could not rebuild it in time: the ISR would find nothing ready and
    // repeat the frame on the pins, a frame's time the ramps never stepped for. Keep it then.
    const uint16_t left = static_cast<uint16_t>(frame_start + gap - TCNT1);
    was = ready && left > kEarlyBudgetTicks && left <= gap;
    if (was) ready = false;
  }
  return was;
}

void publish(const uint16_t* ticks, uint8_t attached_mask, uint16_t gap_ticks) {
  Schedule* back = active == &sched[0] ? &sched[1] : &sched[0];
  // The frame on the pins (or the last one, between frames): its rises decide how soon each channel may
  // pulse again. The ISR swaps `active` only when `ready`, which is false while this runs.
  const Schedule* prev = active;
  const uint16_t prev_end = static_cast<uint16_t>(prev->ev[prev->n - 1].at + kTailTicks);
  if (gap_ticks == 0) {
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { gap_ticks = gap; }
  }
  // never before the previous frame's last fall + the tail
  const uint16_t g = gap_ticks > prev_end ? gap_ticks : prev_end;

  // Each channel rises as the one before it falls, unless that is within kMinPeriodTicks of its rise in
  // the previous frame (g ticks before this one): then it alone waits, in a gap of its own, so that a
  // frame started early for a line waits for no channel but the one that must. One pass writes the rises
  // and the events' times; which port each event stores to depends only on the attached and the delayed
  // channels, so the ports are written (second pass) only when those differ from what this schedule was
  // last built for (rarely: the common case changes only the times).
  uint16_t at = 0;
  bool slot_b = false;
  uint8_t slot_b_mask = 0;
  uint8_t delayed = 0;
  uint8_t e = 0;
  Event* ev = back->ev;
  ev[0].at = 0;
  uint8_t bits = attached_mask;
  uint8_t m = 1;  // 1 << ch
  for (uint8_t ch = 0; ch < config::kChannels;
       ++ch, bits = static_cast<uint8_t>(bits >> 1), m = static_cast<uint8_t>(m << 1)) {
    if (!(bits & 1u)) {
      back->rise[ch] = kNoRise;
      continue;
    }
    uint16_t r = at;
    const uint16_t before = prev->rise[ch];
    if (before != kNoRise) {
      // g + r - prev_rise >= min_period, one tick more when the rise moves from the second store slot to
      // the first (6 cycles sooner). In 16 bits: the previous rise is before the previous frame's end and
      // so before g, and `since` (its distance to this frame's start) is positive; the rise must come
      // `need` = min_period (+1) - since after the start, when that is positive.
      const uint16_t since = static_cast<uint16_t>(g - before);
      const uint16_t period = static_cast<uint16_t>(kMinPeriodTicks + ((prev->slot_b & m) && !slot_b ? 1u : 0u));
      if (since < period) {
        const uint16_t need = static_cast<uint16_t>(period - since);
        if (need > r) {
          // an edge of its own, far enough after the fall before it for the ISR to wake for both
          const uint16_t split = static_cast<uint16_t>(at + kSplitTicks);
          r = need > split ? need : split;
          delayed = static_cast<uint8_t>(delayed | m);
          ev[++e].at = r;  // its rise is an event of its own
        }
      }
    }
    back->rise[ch] = r;
    if (slot_b) slot_b_mask = static_cast<uint8_t>(slot_b_mask | m);
    at = static_cast<uint16_t>(r + ticks[ch]);
    ev[++e].at = at;  // its fall
    slot_b = !slot_b;
  }

  if (!(back->built && back->mask == attached_mask && back->delayed == delayed)) {
    // the event where each pulse rises (the frame start, the previous pulse's fall, or its own) and falls
    set_none(ev[0], false);
    set_none(ev[0], true);
    uint8_t k = 0;
    slot_b = false;
    bits = attached_mask;
    m = 1;
    for (uint8_t ch = 0; ch < config::kChannels;
         ++ch, bits = static_cast<uint8_t>(bits >> 1), m = static_cast<uint8_t>(m << 1)) {
      if (!(bits & 1u)) continue;
      if (delayed & m) {
        ++k;
        set_none(ev[k], false);
        set_none(ev[k], true);
      }
      set_edge(ev[k], slot_b, ch, true);
      ++k;
      set_none(ev[k], false);
      set_none(ev[k], true);
      set_edge(ev[k], slot_b, ch, false);  // falls in the same store slot it rose in
      slot_b = !slot_b;
    }
  }
  back->n = static_cast<uint8_t>(e + 1);
  uint16_t len = kFrameTicks;
  if (static_cast<uint32_t>(at) + kTailTicks > len) len = static_cast<uint16_t>(at + kTailTicks);
  back->length = len;
  back->min_after = g;  // the delays above hold for a start g or more after the previous one
  back->slot_b = slot_b_mask;
  back->mask = attached_mask;
  back->delayed = delayed;
  back->built = true;
  ready = true;  // volatile store after the plain stores above: the ISR sees a complete schedule
}

namespace {
constexpr uint16_t kTicksPerMs = 2000;
// ceil(t / 2000) for t < 65536, by counting (at most 33 steps) instead of libgcc's __udivmodhi4/si4.
uint8_t ceil_ms(uint16_t t) {
  uint8_t ms = 0;
  for (uint16_t at = 0; at < t && ms < 33; at = static_cast<uint16_t>(at + kTicksPerMs)) ++ms;
  return ms;
}
// The gap `g` in whole ms (rounded down) for the ramps: a gap start_early() set is whole ms, the regular
// one is 20.
uint8_t gap_ms(uint16_t g) {
  if (g >= kFrameTicks) return kFrameMs;
  uint8_t ms = 0;
  for (uint16_t left = g; left >= kTicksPerMs; left = static_cast<uint16_t>(left - kTicksPerMs)) ++ms;
  return ms;
}
}  // namespace

uint8_t early_ms() {
  uint16_t elapsed, planned;
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
    elapsed = static_cast<uint16_t>(TCNT1 - frame_start);
    planned = gap;
  }
  // no sooner than the first channel's minimum period (a later channel that needs more waits alone,
  // publish()), not before the frame on the pins ends (publish() would move the start there, and the
  // ramps would be stepped twice), and not before this firmware can have the frame ready. Nothing is
  // published while main asks (retract() or the ISR took it), so `active` stays put.
  uint32_t soonest = static_cast<uint32_t>(elapsed) + kEarlyBudgetTicks;
  if (soonest < kMinPeriodTicks) soonest = kMinPeriodTicks;
  const Schedule* on = active;
  const uint16_t end = static_cast<uint16_t>(on->ev[on->n - 1].at + kTailTicks);
  if (soonest < end) soonest = end;
  if (soonest >= planned) return gap_ms(planned);  // the start already planned is the soonest
  return ceil_ms(static_cast<uint16_t>(soonest));  // soonest < planned, a uint16
}

uint8_t start_early(uint8_t ms) {
  // The ms arithmetic (counting loops, up to ~250 cycles) runs with interrupts on: only the reads it
  // starts from and the final check-and-store are atomic, so this never holds off the servo ISR for
  // longer than kMaxBlockCycles allows. The ISR changes `gap` only at a frame start (when it takes the
  // published frame: `ready` false) and at the frame's last event; a changed `gap` starts over.
  for (;;) {
    uint16_t planned;
    bool published;
    const Schedule* on;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
      planned = gap;
      published = ready;
      on = active;
    }
    const uint8_t planned_ms = gap_ms(planned);
    if (!published || ms >= planned_ms) return planned_ms;  // taken already, or nothing sooner to plan
    // the published schedule; it stays put while `ready` (the ISR swaps `active` only when it takes it)
    const Schedule* back = on == &sched[0] ? &sched[1] : &sched[0];
    uint16_t g = static_cast<uint16_t>(ms * kTicksPerMs);
    if (g < back->min_after) g = static_cast<uint16_t>(ceil_ms(back->min_after) * kTicksPerMs);
    bool moved = false, again = false;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
      if (gap != planned) {
        again = true;
        break;
      }
      if (!ready) break;  // taken meanwhile: the plan stands
      const uint16_t start = frame_start;
      const uint16_t elapsed = static_cast<uint16_t>(TCNT1 - start);
      constexpr uint16_t kAhead = kLeadTicks + 32u;  // the least time left before the new start
      if (g >= planned || g <= kAhead || elapsed >= static_cast<uint16_t>(g - kAhead)) break;  // keep the plan
      gap = g;
      moved = true;
      if (idx == 0) {
        // the ISR has already set up the wait for the planned start: move it
        const uint16_t at = static_cast<uint16_t>(start + g);
        next_at = at;
        OCR1A = static_cast<uint16_t>(at - kLeadTicks);
        TIFR1 = _BV(OCF1A);
      }
    }
    if (again) continue;
    return moved ? gap_ms(g) : planned_ms;
  }
}

uint32_t now_ticks() {
  uint32_t base;
  uint16_t start, t;
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
    base = ticks_at_frame;
    start = frame_start;
    t = TCNT1;
  }
  return base + static_cast<uint16_t>(t - start);
}

uint32_t now_ms() {
  // Counted up from the tick clock by subtraction instead of a 32-bit division at every line: the main
  // loop calls this at least once a frame, so the loop runs at most ~33 times.
  static uint32_t ms = 0;
  static uint32_t ms_at_ticks = 0;  // tick time of the start of millisecond `ms`
  uint32_t gone = now_ticks() - ms_at_ticks;
  while (gone > 0xFFFFu) {  // only when the loop has not called it for 32 ms
    gone -= kTicksPerMs;
    ms_at_ticks += kTicksPerMs;
    ++ms;
  }
  // the usual case, at most 32 steps in 16 bits
  uint16_t left = static_cast<uint16_t>(gone);
  uint8_t n = 0;
  while (left >= kTicksPerMs) {
    left = static_cast<uint16_t>(left - kTicksPerMs);
    ++n;
  }
  ms_at_ticks += static_cast<uint16_t>(n * kTicksPerMs);  // n <= 32: 64 000 at most
  ms += n;
  return ms;
}

}  // namespace servo
}  // namespace telearm

using namespace telearm::servo;

// Times are uint16 timer values that wrap every 32.8 ms; a frame (40000 ticks) is longer than half
// of that, so "is it still ahead?" is always asked as "fewer ticks gone since the last event than the
// distance to the next one", never as a signed difference.
ISR(TIMER1_COMPA_vect) {
  for (;;) {
    const uint16_t t = next_at;
    const uint16_t dist = static_cast<uint16_t>(t - last_at);
    const uint8_t i = idx;
    if (i == 0 && ready) {
      // Take the published frame at the last moment (kLeadTicks before it starts), so that a command
      // applied up to then still makes this frame.
      active = active == &sched[0] ? &sched[1] : &sched[0];
      ready = false;
      taken_count = static_cast<uint8_t>(taken_count + 1);
    }
    Schedule* s = active;
    const Event& e = s->ev[i];
    volatile uint8_t* pa = reg(e.pa);
    volatile uint8_t* pb = reg(e.pb);
    const uint8_t a_and = e.a_and, a_or = e.a_or, b_and = e.b_and, b_or = e.b_or;
    OCR1A = t;
    TIFR1 = _BV(OCF1A);
    if (static_cast<uint16_t>(TCNT1 - last_at) + 2u <= dist) {
      while (!(TIFR1 & _BV(OCF1A))) {
      }
    }
    *pa = static_cast<uint8_t>((*pa & a_and) | a_or);
    *pb = static_cast<uint8_t>((*pb & b_and) | b_or);
    last_at = t;

    if (i == 0) {
      ticks_at_frame += static_cast<uint16_t>(t - frame_start);
      frame_start = t;
      gap = s->length;  // main may bring it in (start_early) for a line applied during this frame
    }
    uint8_t ni = static_cast<uint8_t>(i + 1);
    uint16_t nt;
    if (ni >= s->n) {
      // the next frame starts after `gap`, and never before its channels may pulse again
      uint16_t g = gap;
      if (ready) {
        const Schedule* nx = s == &sched[0] ? &sched[1] : &sched[0];
        if (nx->min_after > g) g = nx->min_after;
      }
      gap = g;
      nt = static_cast<uint16_t>(frame_start + g);
      ni = 0;
    } else {
      nt = static_cast<uint16_t>(frame_start + s->ev[ni].at);
    }
    idx = ni;
    next_at = nt;
    const uint16_t ahead = static_cast<uint16_t>(nt - t);
    OCR1A = static_cast<uint16_t>(nt - kLeadTicks);
    TIFR1 = _BV(OCF1A);
    if (static_cast<uint16_t>(TCNT1 - t) + kLeadTicks + 2u <= ahead) return;
    // the next edge is too close to leave: do it in this invocation
  }
}
