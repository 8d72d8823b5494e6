#include "protocol_v0.h"

namespace telearm_reference {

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
constexpr uint32_t kMaxMillis = 60000;      // millis 0 to 60000
inline bool is_digit(uint8_t c) { return c >= '0' && c <= '9'; }
inline bool is_wsp(uint8_t c) { return c == ' ' || c == '\t'; }
}  // namespace

Parser::Parser(const uint8_t* ids, uint8_t n_ids) : ids_(ids), n_ids_(n_ids) {
  reset_line();
  done_count_ = 0;
  done_error_ = Error::None;
}

void Parser::reset_line() {
  count_ = 0;
  error_ = Error::None;
  st_ = St::Between;
  length_ = 0;
  single_on_line_ = false;
  in_body_ = false;
  cur_ = Frame{FrameKind::Move, 0, 0, 0};
}

void Parser::fail(Error e) {
  error_ = e;
  st_ = St::Discard;
}

bool Parser::id_to_channel(uint32_t id, uint8_t* channel) const {
  for (uint8_t i = 0; i < n_ids_; ++i) {
    if (ids_[i] == id) {
      *channel = i;
      return true;
    }
  }
  return false;
}

int8_t Parser::hex(uint8_t c) {
  if (c >= '0' && c <= '9') return static_cast<int8_t>(c - '0');
  if (c >= 'A' && c <= 'F') return static_cast<int8_t>(c - 'A' + 10);
  if (c >= 'a' && c <= 'f') return static_cast<int8_t>(c - 'a' + 10);
  return -1;
}

// The body ended with '*' (a checksum follows) or '>' (the frame ends).
void Parser::end_body(uint8_t byte) {
  if (byte == '*') {
    in_body_ = false;
    sum_ = 0;
    sum_digits_ = 0;
    st_ = St::Sum;
  } else {
    finish_frame();
  }
}

void Parser::finish_frame() {
  in_body_ = false;
  frames_[count_++] = cur_;
  st_ = St::Between;
}

Parser::Result Parser::feed(uint8_t c) {
  if (c == '\n') {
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
  if (st_ == St::Discard) return Result::Pending;
  if (++length_ > kMaxLineBytes) {
    fail(Error::Length);
    return Result::Pending;
  }
  if (in_body_ && c != '*' && c != '>') xor_ = static_cast<uint8_t>(xor_ ^ c);

  switch (st_) {
    case St::Between:
      if (is_wsp(c)) return Result::Pending;
      if (c == '\r') {
        st_ = St::AfterCr;
        return Result::Pending;
      }
      if (c != '<' || single_on_line_) {
        fail(Error::Syntax);
        return Result::Pending;
      }
      if (count_ >= kMaxFrames) {
        fail(Error::Full);
        return Result::Pending;
      }
      st_ = St::Head;
      xor_ = 0;
      in_body_ = true;
      cur_ = Frame{FrameKind::Move, 0, 0, 0};
      num_ = 0;
      digits_ = 0;
      return Result::Pending;
    case St::AfterCr:
      fail(Error::Syntax);  // a CR is allowed only right before the LF
      return Result::Pending;
    case St::Head:
      if (is_digit(c)) {
        cur_.kind = FrameKind::Move;
        num_ = static_cast<uint32_t>(c - '0');
        digits_ = 1;
        st_ = St::Id;
      } else if (c == '?' || c == 'V') {
        if (count_ != 0) {
          fail(Error::Syntax);  // status/version must be the only frame on the line
          return Result::Pending;
        }
        cur_.kind = c == '?' ? FrameKind::Status : FrameKind::Version;
        cur_.channel = 0;
        cur_.value = 0;
        cur_.speed = 0;
        single_on_line_ = true;
        st_ = St::Single;
      } else if (c == 'X') {
        cur_.kind = FrameKind::DetachAll;
        cur_.channel = 0;
        cur_.value = 0;
        cur_.speed = 0;
        st_ = St::DetachHead;
      } else if (c == 'W') {
        cur_.kind = FrameKind::Watchdog;
        cur_.channel = 0;
        cur_.speed = 0;
        st_ = St::WatchHead;
      } else {
        fail(Error::Syntax);
      }
      return Result::Pending;
    case St::Id:
      if (is_digit(c)) {
        if (++digits_ > 2) return fail(Error::Syntax), Result::Pending;
        num_ = num_ * 10 + static_cast<uint32_t>(c - '0');
      } else if (c == ',') {
        if (!id_to_channel(num_, &cur_.channel)) return fail(Error::Id), Result::Pending;
        num_ = 0;
        digits_ = 0;
        st_ = St::AngleInt;
      } else {
        fail(Error::Syntax);
      }
      return Result::Pending;
    case St::AngleInt:
      if (is_digit(c)) {
        if (++digits_ > 3) return fail(Error::Syntax), Result::Pending;
        num_ = num_ * 10 + static_cast<uint32_t>(c - '0');
      } else if (c == '.' && digits_ > 0) {
        st_ = St::AngleFrac;
      } else if (c == ',' && digits_ > 0) {
        num_ *= 10;
        goto angle_done;
      } else {
        fail(Error::Syntax);
      }
      return Result::Pending;
    case St::AngleFrac:
      if (!is_digit(c)) return fail(Error::Syntax), Result::Pending;
      num_ = num_ * 10 + static_cast<uint32_t>(c - '0');
      st_ = St::AngleEnd;
      return Result::Pending;
    case St::AngleEnd:
      if (c != ',') return fail(Error::Syntax), Result::Pending;
    angle_done:
      if (num_ > kMaxAngleTenths) return fail(Error::Range), Result::Pending;
      cur_.value = static_cast<uint16_t>(num_);
      num_ = 0;
      digits_ = 0;
      st_ = St::Speed;
      return Result::Pending;
    case St::Speed:
      if (is_digit(c)) {
        if (++digits_ > 4) return fail(Error::Syntax), Result::Pending;
        num_ = num_ * 10 + static_cast<uint32_t>(c - '0');
      } else if ((c == '*' || c == '>') && digits_ > 0) {
        if (num_ > kMaxSpeed) return fail(Error::Range), Result::Pending;
        cur_.speed = static_cast<uint16_t>(num_);
        end_body(c);
      } else {
        fail(Error::Syntax);
      }
      return Result::Pending;
    case St::Single:
      if (c == '*' || c == '>') {
        end_body(c);
      } else {
        fail(Error::Syntax);
      }
      return Result::Pending;
    case St::DetachHead:
      if (c == ',') {
        cur_.kind = FrameKind::Detach;
        num_ = 0;
        digits_ = 0;
        st_ = St::DetachId;
      } else if (c == '*' || c == '>') {
        end_body(c);
      } else {
        fail(Error::Syntax);
      }
      return Result::Pending;
    case St::DetachId:
      if (is_digit(c)) {
        if (++digits_ > 2) return fail(Error::Syntax), Result::Pending;
        num_ = num_ * 10 + static_cast<uint32_t>(c - '0');
      } else if ((c == '*' || c == '>') && digits_ > 0) {
        if (!id_to_channel(num_, &cur_.channel)) return fail(Error::Id), Result::Pending;
        end_body(c);
      } else {
        fail(Error::Syntax);
      }
      return Result::Pending;
    case St::WatchHead:
      if (c != ',') return fail(Error::Syntax), Result::Pending;
      num_ = 0;
      digits_ = 0;
      st_ = St::Millis;
      return Result::Pending;
    case St::Millis:
      if (is_digit(c)) {
        if (++digits_ > 5) return fail(Error::Syntax), Result::Pending;
        num_ = num_ * 10 + static_cast<uint32_t>(c - '0');
      } else if ((c == '*' || c == '>') && digits_ > 0) {
        if (num_ > kMaxMillis) return fail(Error::Range), Result::Pending;
        cur_.value = static_cast<uint16_t>(num_);
        end_body(c);
      } else {
        fail(Error::Syntax);
      }
      return Result::Pending;
    case St::Sum:
      if (sum_digits_ < 2) {
        int8_t h = hex(c);
        if (h < 0) return fail(Error::Syntax), Result::Pending;
        sum_ = static_cast<uint8_t>((sum_ << 4) | static_cast<uint8_t>(h));
        ++sum_digits_;
      } else if (c == '>') {
        if (sum_ != xor_) return fail(Error::Checksum), Result::Pending;
        finish_frame();
      } else {
        fail(Error::Syntax);
      }
      return Result::Pending;
    case St::Discard:
      break;
  }
  return Result::Pending;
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
