#include "protocol.h"

namespace telearm {

const char* error_name(Error e) {
  switch (e) {
    case Error::Syntax: return "SYNTAX";
    case Error::Range: return "RANGE";
    case Error::Checksum: return "CHECKSUM";
    case Error::Id: return "ID";
    case Error::Length: return "LENGTH";
    case Error::Full: return "FULL";
    case Error::None: break;
  }
  return "";
}

namespace {
constexpr uint16_t kMaxAngleTenths = 1800;  // angle 0.0 to 180.0
constexpr uint16_t kMaxSpeed = 1000;        // speed 0 to 1000
constexpr uint16_t kMaxMillis = 60000;      // millis 0 to 60000
inline bool is_wsp(uint8_t c) { return c == ' ' || c == '\t'; }
// The hex digit's value, or 0xFF.
inline uint8_t hex(uint8_t c) {
  uint8_t d = static_cast<uint8_t>(c - '0');
  if (d <= 9) return d;
  d = static_cast<uint8_t>((c | 0x20) - 'a');  // either case
  return d <= 5 ? static_cast<uint8_t>(d + 10) : 0xFF;
}
}  // namespace

Parser::Parser(const uint8_t* ids, uint8_t n_ids) : num_(0), ids_(ids), n_ids_(n_ids) {
  reset_line();
  done_count_ = 0;
  done_error_ = Error::None;
}

void Parser::reset_line() {
  count_ = 0;
  error_ = Error::None;
  st_ = St::Between;
  digit_room_ = 0;
  length_ = 0;
  single_on_line_ = false;
  cur_ = Frame{FrameKind::Move, 0, 0, 0};
}

bool Parser::id_to_channel(uint8_t id, uint8_t* channel) const {
  for (uint8_t i = 0; i < n_ids_; ++i) {
    if (ids_[i] == id) {
      *channel = i;
      return true;
    }
  }
  return false;
}

void Parser::end_body(uint8_t byte) {
  if (byte == '*') {
    body_xor_ = static_cast<uint8_t>(xor_ ^ '*');
    sum_ = 0;
    sum_digits_ = 0;
    st_ = St::Sum;
  } else {
    finish_frame();
  }
}

void Parser::finish_frame() {
  frames_[count_++] = cur_;
  st_ = St::Between;
}

Parser::Result Parser::end_line() {
  // Every LF is a fresh start.
  Result r;
  if (st_ == St::Discard) {
    r = Result::Failed;
  } else if (st_ != St::Between && st_ != St::AfterCr) {
    error_ = Error::Syntax;  // LF inside a frame
    r = Result::Failed;
  } else {
    r = count_ == 0 ? Result::Empty : Result::Batch;
  }
  done_error_ = r == Result::Failed ? error_ : Error::None;
  done_count_ = r == Result::Batch ? count_ : 0;
  reset_line();
  return r;
}

uint8_t Parser::digit_room(St st) {
  switch (st) {
    case St::Id: return 2;
    case St::AngleInt: return 3;
    case St::Speed: return 4;
    case St::DetachId: return 2;
    case St::Millis: return 5;
    default: return 0;
  }
}

// Every byte but feed()'s fast one: numbers are 16-bit, and the checksum XOR is one unconditional
// store (the body's value is taken at '*').
inline Parser::Result Parser::step(uint8_t c) {
  if (c == '\n') return end_line();
  const St st = st_;
  if (st == St::Discard) return Result::Pending;
  if (length_ == kMaxLineBytes) {
    fail(Error::Length);
    return Result::Pending;
  }
  ++length_;
  xor_ = static_cast<uint8_t>(xor_ ^ c);
  const uint8_t d = static_cast<uint8_t>(c - '0');

  switch (st) {
    case St::Id:
      if (d <= 9) {
        if (++digits_ > 2) break;
        num_ = static_cast<uint16_t>(num_ * 10u + d);
        return Result::Pending;
      }
      if (c != ',') break;
      if (!id_to_channel(static_cast<uint8_t>(num_), &cur_.channel)) {
        fail(Error::Id);
        return Result::Pending;
      }
      num_ = 0;
      digits_ = 0;
      st_ = St::AngleInt;
      return Result::Pending;
    case St::AngleInt:
      if (d <= 9) {
        if (++digits_ > 3) break;
        num_ = static_cast<uint16_t>(num_ * 10u + d);
        return Result::Pending;
      }
      if (digits_ == 0) break;
      if (c == '.') {
        st_ = St::AngleFrac;
        return Result::Pending;
      }
      if (c != ',') break;
      num_ = static_cast<uint16_t>(num_ * 10u);
      goto angle_done;
    case St::AngleFrac:
      if (d > 9) break;
      num_ = static_cast<uint16_t>(num_ * 10u + d);
      st_ = St::AngleEnd;
      return Result::Pending;
    case St::AngleEnd:
      if (c != ',') break;
    angle_done:
      if (num_ > kMaxAngleTenths) {
        fail(Error::Range);
        return Result::Pending;
      }
      cur_.value = num_;
      num_ = 0;
      digits_ = 0;
      st_ = St::Speed;
      return Result::Pending;
    case St::Speed:
      if (d <= 9) {
        if (++digits_ > 4) break;
        num_ = static_cast<uint16_t>(num_ * 10u + d);
        return Result::Pending;
      }
      if ((c != '*' && c != '>') || digits_ == 0) break;
      if (num_ > kMaxSpeed) {
        fail(Error::Range);
        return Result::Pending;
      }
      cur_.speed = num_;
      end_body(c);
      return Result::Pending;
    case St::Between:
      if (c == '<') {
        if (single_on_line_) break;
        if (count_ >= kMaxFrames) {
          fail(Error::Full);
          return Result::Pending;
        }
        st_ = St::Head;
        xor_ = 0;
        cur_ = Frame{FrameKind::Move, 0, 0, 0};
        num_ = 0;
        digits_ = 0;
        return Result::Pending;
      }
      if (is_wsp(c)) return Result::Pending;
      if (c != '\r') break;
      st_ = St::AfterCr;
      return Result::Pending;
    case St::AfterCr:
      break;  // a CR is allowed only right before the LF
    case St::Head:
      if (d <= 9) {
        cur_.kind = FrameKind::Move;
        num_ = d;
        digits_ = 1;
        st_ = St::Id;
      } else if (c == '?' || c == 'V') {
        if (count_ != 0) break;  // status/version must be the only frame on the line
        cur_.kind = c == '?' ? FrameKind::Status : FrameKind::Version;
        single_on_line_ = true;
        st_ = St::Single;
      } else if (c == 'X') {
        cur_.kind = FrameKind::DetachAll;
        st_ = St::DetachHead;
      } else if (c == 'W') {
        cur_.kind = FrameKind::Watchdog;
        st_ = St::WatchHead;
      } else {
        break;
      }
      return Result::Pending;
    case St::Single:
      if (c != '*' && c != '>') break;
      end_body(c);
      return Result::Pending;
    case St::DetachHead:
      if (c == ',') {
        cur_.kind = FrameKind::Detach;
        num_ = 0;
        digits_ = 0;
        st_ = St::DetachId;
        return Result::Pending;
      }
      if (c != '*' && c != '>') break;
      end_body(c);
      return Result::Pending;
    case St::DetachId:
      if (d <= 9) {
        if (++digits_ > 2) break;
        num_ = static_cast<uint16_t>(num_ * 10u + d);
        return Result::Pending;
      }
      if ((c != '*' && c != '>') || digits_ == 0) break;
      if (!id_to_channel(static_cast<uint8_t>(num_), &cur_.channel)) {
        fail(Error::Id);
        return Result::Pending;
      }
      end_body(c);
      return Result::Pending;
    case St::WatchHead:
      if (c != ',') break;
      num_ = 0;
      digits_ = 0;
      st_ = St::Millis;
      return Result::Pending;
    case St::Millis:
      if (d <= 9) {
        if (++digits_ > 5) break;
        num_ = num_ > kSaturateAbove ? 0xFFFFu : static_cast<uint16_t>(num_ * 10u + d);
        return Result::Pending;
      }
      if ((c != '*' && c != '>') || digits_ == 0) break;
      if (num_ > kMaxMillis) {
        fail(Error::Range);
        return Result::Pending;
      }
      cur_.value = num_;
      end_body(c);
      return Result::Pending;
    case St::Sum:
      if (sum_digits_ < 2) {
        const uint8_t h = hex(c);
        if (h == 0xFF) break;
        sum_ = static_cast<uint8_t>((sum_ << 4) | h);
        ++sum_digits_;
        return Result::Pending;
      }
      if (c != '>') break;
      if (sum_ != body_xor_) {
        fail(Error::Checksum);
        return Result::Pending;
      }
      finish_frame();
      return Result::Pending;
    case St::Discard:
      return Result::Pending;
  }
  fail(Error::Syntax);  // every `break` above: a byte the grammar does not allow here
  return Result::Pending;
}

Parser::Result Parser::feed_slow(uint8_t c) {
  const Result r = step(c);
  digit_room_ = digit_room(st_);
  return r;
}

uint8_t format_uint(char* buf, uint16_t v) {
  char tmp[5];
  uint8_t n = 0;
  do {
    tmp[n++] = static_cast<char>('0' + v % 10u);
    v = static_cast<uint16_t>(v / 10u);
  } while (v != 0);
  for (uint8_t i = 0; i < n; ++i) buf[i] = tmp[n - 1 - i];
  return n;
}

uint8_t format_tenths(char* buf, uint16_t tenths) {
  uint8_t n = format_uint(buf, tenths / 10u);
  buf[n++] = '.';
  buf[n++] = static_cast<char>('0' + tenths % 10u);
  return n;
}

}  // namespace telearm
