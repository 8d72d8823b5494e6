#include "controller.h"

namespace telearm {

static_assert(config::kChannels <= 8, "attached_ is one byte");
static_assert(Parser::kMaxFrames < 20, "reply_ok writes at most two digits");

namespace {
// 1 << ch without the AVR's shift loop
constexpr uint8_t kBit[8] = {1, 2, 4, 8, 16, 32, 64, 128};

uint8_t copy(char* dst, const char* src) {
  uint8_t n = 0;
  while (src[n] != '\0') {
    dst[n] = src[n];
    ++n;
  }
  return n;
}
// mdeg -> tenths, rounded half up
uint16_t tenths(uint32_t mdeg) { return static_cast<uint16_t>((mdeg + 50u) / 100u); }
}  // namespace

Controller::Controller(WriteFn write, void* ctx)
    : write_(write), ctx_(ctx), ids_{}, parser_(ids_, config::kChannels) {
  for (uint8_t i = 0; i < config::kChannels; ++i) {
    const config::ChannelConfig& c = config::kChannelTable[i];
    ids_[i] = c.id;
    ch_[i].limits = ChannelLimits(c);
    uint32_t rest = ch_[i].limits.clamp_mdeg(static_cast<uint32_t>(c.rest_tenths) * 100u);
    ch_[i].ramp.base = ch_[i].ramp.next = ch_[i].ramp.target = rest;
    ch_[i].ramp.speed = 0;
  }
  watchdog_.set(config::kDefaultWatchdogMs, 0);
}

bool Controller::line_end(Parser::Result r, uint32_t now_ms) {
  switch (r) {
    case Parser::Result::Pending:
    case Parser::Result::Empty:
      return false;
    case Parser::Result::Failed:
      reply_err(parser_.error());
      return false;
    case Parser::Result::Batch:
      break;
  }
  const Frame* f = parser_.frames();
  if (parser_.count() == 1 && f[0].kind == FrameKind::Status) {
    reply_pos();
    return false;
  }
  if (parser_.count() == 1 && f[0].kind == FrameKind::Version) {
    reply_ver();
    return false;
  }
  apply(now_ms);
  return true;
}

void Controller::apply(uint32_t now_ms) {
  const Frame* f = parser_.frames();
  const uint8_t n = parser_.count();
  uint8_t applied = 0;
  bool moved = false;
  uint8_t attached = attached_;
  for (uint8_t i = 0; i < n; ++i) {
    const Frame& fr = f[i];
    const FrameKind kind = fr.kind;
    if (kind == FrameKind::Move) {  // nearly every frame: first, without the switch
      const uint8_t ch = fr.channel;
      Channel& c = ch_[ch];
      Ramp& r = c.ramp;
      r.target = c.limits.clamp_tenths(fr.value);
      r.speed = fr.speed;
      attached = static_cast<uint8_t>(attached | kBit[ch]);
      moved = true;
      ++applied;
    } else if (kind == FrameKind::Detach) {
      attached = static_cast<uint8_t>(attached & ~kBit[fr.channel]);
      ++applied;
    } else if (kind == FrameKind::DetachAll) {
      attached = 0;
      ++applied;
    } else if (kind == FrameKind::Watchdog) {
      watchdog_.set(fr.value, now_ms);
    }
    // Status and Version: the parser stages these only alone on their line (line_end answers them)
  }
  attached_ = attached;
  if (moved) watchdog_.kick(now_ms);
  reply_ok(applied);
}

bool Controller::poll(uint32_t now_ms) {
  if (!watchdog_.poll(now_ms)) return false;
  timeout_action();
  static const char kEvt[] = "EVT TIMEOUT\n";
  write_(ctx_, kEvt, sizeof(kEvt) - 1);
  return true;
}

void Controller::timeout_action() {
  if (config::kTimeoutAction == config::TimeoutAction::Detach) {
    attached_ = 0;
  } else {
    for (uint8_t i = 0; i < config::kChannels; ++i) ch_[i].ramp.hold();
  }
}

void Controller::advance() {
  for (uint8_t i = 0; i < config::kChannels; ++i) {
    if (attached(i)) {
      ch_[i].ramp.advance();
    } else {
      ch_[i].ramp.base = ch_[i].ramp.next;  // a limp servo does not follow its ramp
    }
  }
}

void Controller::recompute(uint8_t ms) {
  for (uint8_t i = 0; i < config::kChannels; ++i) {
    if (attached(i)) {
      ch_[i].ramp.recompute(ms);
    } else {
      ch_[i].ramp.next = ch_[i].ramp.base;
    }
  }
}

void Controller::recompute(uint8_t ms, uint16_t* ticks) {
  uint8_t bits = attached_;
  for (uint8_t i = 0; i < config::kChannels; ++i, bits = static_cast<uint8_t>(bits >> 1)) {
    Channel& c = ch_[i];
    Ramp& r = c.ramp;
    if (bits & 1u) {
      r.recompute(ms);
      ticks[i] = c.limits.pulse_ticks(r.next);
    } else {
      r.next = r.base;
      ticks[i] = 0;
    }
  }
}

void Controller::next_pulses(uint16_t* ticks) const {
  uint8_t bits = attached_;
  for (uint8_t i = 0; i < config::kChannels; ++i, bits = static_cast<uint8_t>(bits >> 1))
    ticks[i] = (bits & 1u) ? ch_[i].limits.pulse_ticks(ch_[i].ramp.next) : 0;
}

void Controller::reply_ok(uint8_t n) {
  // n <= 16 (a line's frames): one or two digits without format_uint's divisions, at every line
  char buf[6] = {'O', 'K', ' '};
  uint8_t k = 3;
  if (n >= 10) {
    buf[k++] = '1';
    n = static_cast<uint8_t>(n - 10);
  }
  buf[k++] = static_cast<char>('0' + n);
  buf[k++] = '\n';
  write_(ctx_, buf, k);
}

void Controller::reply_err(Error e) {
  char buf[16];
  uint8_t k = copy(buf, "ERR ");
  k = static_cast<uint8_t>(k + copy(buf + k, error_name(e)));
  buf[k++] = '\n';
  write_(ctx_, buf, k);
}

void Controller::reply_ver() {
  char buf[24];
  uint8_t k = copy(buf, "VER telearm-fw ");
  k = static_cast<uint8_t>(k + format_uint(buf + k, config::kProtocolVersion));
  buf[k++] = ' ';
  k = static_cast<uint8_t>(k + format_uint(buf + k, config::kChannels));
  buf[k++] = '\n';
  write_(ctx_, buf, k);
}

void Controller::reply_pos() {
  // "POS" + per channel " id:ccc.c:ttt.t:S" (at most 16 chars) + LF
  char buf[3 + 16 * config::kChannels + 1];
  uint8_t k = copy(buf, "POS");
  for (uint8_t i = 0; i < config::kChannels; ++i) {
    buf[k++] = ' ';
    k = static_cast<uint8_t>(k + format_uint(buf + k, ids_[i]));
    buf[k++] = ':';
    k = static_cast<uint8_t>(k + format_tenths(buf + k, tenths(ch_[i].ramp.base)));
    buf[k++] = ':';
    k = static_cast<uint8_t>(k + format_tenths(buf + k, tenths(ch_[i].ramp.target)));
    buf[k++] = ':';
    buf[k++] = attached(i) ? 'A' : 'D';
  }
  buf[k++] = '\n';
  write_(ctx_, buf, k);
}

}  // namespace telearm
