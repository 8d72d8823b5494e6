// libFuzzer target: arbitrary bytes into the portable controller (parser + apply + ramps + watchdog).
// Besides memory and UB errors (ASan/UBSan), it checks invariants that must hold for any input:
// every output line is a well-formed reply or event, no more replies than LFs, targets and pulses
// stay inside the hard limits, and after any input an LF makes a fresh start ("<V>" then answers).
// It is also differential: the parser must agree at every LF with the parser as it was before its
// rewrites (fuzz/reference/protocol_v0.*; today's reads a line in one pass at its LF): the same result,
// error, frame count and frames.
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>

#include "controller.h"
#include "reference/protocol_v0.h"

namespace {

struct Sink {
  std::string out;
  static void write(void* ctx, const char* s, uint8_t n) { static_cast<Sink*>(ctx)->out.append(s, n); }
};

[[noreturn]] void fail(const char* what, const std::string& detail) {
  std::fprintf(stderr, "invariant broken: %s: %s\n", what, detail.c_str());
  std::abort();
}

bool well_formed(const std::string& line) {
  static const char* const kFixed[] = {"ERR SYNTAX", "ERR RANGE", "ERR CHECKSUM", "ERR ID", "ERR LENGTH",
                                       "ERR FULL",   "EVT TIMEOUT", "VER telearm-fw 1 8"};
  for (const char* f : kFixed)
    if (line == f) return true;
  if (line.rfind("OK ", 0) == 0) {
    std::string n = line.substr(3);
    if (n.empty() || n.size() > 2) return false;
    for (char c : n)
      if (c < '0' || c > '9') return false;
    return std::atoi(n.c_str()) <= 16;
  }
  return line.rfind("POS ", 0) == 0 && line.size() > 4;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  Sink sink;
  telearm::Controller ctl(&Sink::write, &sink);
  uint32_t now = 0;
  size_t lfs = 0;
  size_t events = 0;
  uint8_t ids[telearm::config::kChannels];
  for (uint8_t ch = 0; ch < telearm::config::kChannels; ++ch) ids[ch] = telearm::config::kChannelTable[ch].id;
  telearm::Parser now_parser(ids, telearm::config::kChannels);
  telearm_reference::Parser ref_parser(ids, telearm::config::kChannels);
  for (size_t i = 0; i < size; ++i) {
    if (data[i] == '\n') ++lfs;
    const auto a = now_parser.feed(data[i]);
    const auto b = ref_parser.feed(data[i]);
    if (static_cast<int>(a) != static_cast<int>(b)) fail("parser differs from the reference", std::to_string(i));
    if (data[i] == '\n') {
      if (static_cast<int>(now_parser.error()) != static_cast<int>(ref_parser.error()) ||
          now_parser.count() != ref_parser.count())
        fail("parser result differs from the reference", std::to_string(i));
      for (uint8_t k = 0; k < now_parser.count(); ++k) {
        const auto& x = now_parser.frames()[k];
        const auto& y = ref_parser.frames()[k];
        if (static_cast<int>(x.kind) != static_cast<int>(y.kind) || x.channel != y.channel || x.value != y.value ||
            x.speed != y.speed)
          fail("parser frame differs from the reference", std::to_string(i));
      }
    }
    if (ctl.feed(data[i], now)) ctl.recompute();
    if (i % 7 == 6) {  // a servo frame every 7 bytes, 20 ms of clock
      ctl.advance();
      now += 20;
      if (ctl.poll(now)) {
        ++events;
        ctl.recompute();
      }
    }
  }
  for (uint8_t ch = 0; ch < telearm::Controller::channels(); ++ch) {
    const telearm::Ramp& r = ctl.ramp(ch);
    const telearm::ChannelLimits& l = ctl.limits(ch);
    if (r.target < l.lo_mdeg() || r.target > l.hi_mdeg()) fail("target outside limits", std::to_string(r.target));
    uint16_t t = ctl.next_pulse_ticks(ch);
    const auto& c = telearm::config::kChannelTable[ch];
    if (t < c.min_us * 2u || t > c.max_us * 2u) fail("pulse outside limits", std::to_string(t));
  }
  // fresh start at every LF
  const char* probe = "\n<V>\n";
  size_t before = sink.out.size();
  for (const char* p = probe; *p; ++p)
    if (ctl.feed(static_cast<uint8_t>(*p), now)) ctl.recompute();
  std::string tail = sink.out.substr(before);
  if (tail.size() < 19 || tail.compare(tail.size() - 19, 19, "VER telearm-fw 1 8\n") != 0)
    fail("no fresh start after LF", tail);
  lfs += 2;
  // every line well formed, at most one reply per LF
  size_t lines = 0;
  size_t start = 0;
  for (size_t i = 0; i < sink.out.size(); ++i) {
    if (sink.out[i] != '\n') continue;
    std::string line = sink.out.substr(start, i - start);
    if (!well_formed(line)) fail("malformed output line", line);
    if (line != "EVT TIMEOUT") ++lines;
    start = i + 1;
  }
  if (start != sink.out.size()) fail("output without LF", sink.out.substr(start));
  if (lines > lfs) fail("more replies than lines", std::to_string(lines));
  (void)events;
  return 0;
}
