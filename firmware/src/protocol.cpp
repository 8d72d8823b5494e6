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
// The hex digit's value, or 0xFF.
inline uint8_t hex(uint8_t c) {
  uint8_t d = static_cast<uint8_t>(c - '0');
  if (d <= 9) return d;
  d = static_cast<uint8_t>((c | 0x20) - 'a');  // either case
  return d <= 5 ? static_cast<uint8_t>(d + 10) : 0xFF;
}
}  // namespace

Parser::Parser(const uint8_t* ids, uint8_t n_ids)
    : length_(0), overlong_(false), error_(Error::None), ids_(ids), n_ids_(n_ids), done_count_(0),
      done_error_(Error::None) {}

bool Parser::id_to_channel(uint8_t id, uint8_t* channel) const {
  // ids 1..n on channels 0..n-1 (config.h's table, and most robots'): one look, else the search
  const uint8_t guess = static_cast<uint8_t>(id - 1u);
  if (guess < n_ids_ && ids_[guess] == id) {
    *channel = guess;
    return true;
  }
  for (uint8_t i = 0; i < n_ids_; ++i) {
    if (ids_[i] == id) {
      *channel = i;
      return true;
    }
  }
  return false;
}

void Parser::too_long() {
  // The 256th byte: an error in the 255 before it comes first, else the line is too long.
  bool open = false;
  uint8_t n = 0;
  const Error e = parse(kMaxLineBytes, &open, &n);
  error_ = e != Error::None ? e : Error::Length;
  overlong_ = true;
}

Parser::Result Parser::end_line() {
  // Every LF is a fresh start.
  Result r;
  Error e;
  uint8_t n = 0;
  if (overlong_) {
    e = error_;
  } else {
    bool open = false;
    e = parse(length_, &open, &n);
    if (e == Error::None && open) e = Error::Syntax;  // LF inside a frame
    if (e != Error::None) n = 0;
  }
  if (e != Error::None) {
    r = Result::Failed;
  } else {
    r = n == 0 ? Result::Empty : Result::Batch;
  }
  done_error_ = e;
  done_count_ = n;
  length_ = 0;
  overlong_ = false;
  error_ = Error::None;
  return r;
}

// One pass over the line, the grammar of docs/protocol.md as code: where the code is says where in a
// frame the byte is. Every rule that refuses a byte jumps to `syntax`, which tells a real byte (SYNTAX)
// from the sentinel after the line (the line ends inside a frame). The number of digits a field may
// have is the number of digit reads before its terminator is required, so an extra digit fails the
// terminator test at the byte where a per-byte parser fails it.
Error Parser::parse(uint8_t n, bool* open, uint8_t* n_frames) {
  uint8_t* p = buf_;
  const uint8_t* const end = buf_ + n;
  buf_[n] = '\n';  // the sentinel: never in the line (the LF ends it), refused by every rule in a frame
  uint8_t count = 0;
  Frame* out = frames_;  // frames_[count]: a pointer bumped, not an index multiplied by sizeof(Frame)
  bool single = false;  // a status/version frame: nothing may follow it
  Error err = Error::None;
  for (;;) {
    uint8_t c = *p++;
    if (c == '<') {
      if (single) goto syntax;
      if (count >= kMaxFrames) {
        err = Error::Full;
        goto done;
      }
      const uint8_t* const body = p;
      Frame f{FrameKind::Move, 0, 0, 0};
      c = *p++;
      uint8_t d = static_cast<uint8_t>(c - '0');
      if (d <= 9) {
        // <id,angle[.d],speed: each field's digits unrolled, accumulated in 8 bits while they fit, so
        // that a digit is a load, a compare and a MUL rather than a 16-bit shift-and-add in a counted loop
        uint8_t id = d;
        d = static_cast<uint8_t>(*p - '0');
        if (d <= 9) {
          id = static_cast<uint8_t>(id * 10u + d);
          ++p;
        }
        if (*p++ != ',') goto syntax;
        if (!id_to_channel(id, &f.channel)) {
          err = Error::Id;
          goto done;
        }
        // angle: 1 to 3 digits, then ".d," or ","
        d = static_cast<uint8_t>(*p++ - '0');
        if (d > 9) goto syntax;
        uint16_t v = d;
        c = *p++;
        d = static_cast<uint8_t>(c - '0');
        if (d <= 9) {
          uint8_t v8 = static_cast<uint8_t>(static_cast<uint8_t>(v) * 10u + d);  // <= 99
          c = *p++;
          d = static_cast<uint8_t>(c - '0');
          if (d <= 9) {
            v = static_cast<uint16_t>(static_cast<uint16_t>(v8 * 10u) + d);  // <= 999
            c = *p++;
          } else {
            v = v8;
          }
        }
        if (c == '.') {
          d = static_cast<uint8_t>(*p++ - '0');
          if (d > 9) goto syntax;
          v = static_cast<uint16_t>(v * 10u + d);
          if (*p++ != ',') goto syntax;
        } else if (c == ',') {
          v = static_cast<uint16_t>(v * 10u);
        } else {
          goto syntax;
        }
        if (v > kMaxAngleTenths) {
          err = Error::Range;
          goto done;
        }
        f.value = v;
        // speed: 1 to 4 digits, then '*' or '>'
        d = static_cast<uint8_t>(*p++ - '0');
        if (d > 9) goto syntax;
        v = d;
        c = *p++;
        d = static_cast<uint8_t>(c - '0');
        if (d <= 9) {
          uint8_t v8 = static_cast<uint8_t>(static_cast<uint8_t>(v) * 10u + d);  // <= 99
          c = *p++;
          d = static_cast<uint8_t>(c - '0');
          if (d <= 9) {
            v = static_cast<uint16_t>(static_cast<uint16_t>(v8 * 10u) + d);  // <= 999
            c = *p++;
            d = static_cast<uint8_t>(c - '0');
            if (d <= 9) {
              v = static_cast<uint16_t>(v * 10u + d);  // <= 9999
              c = *p++;
            }
          } else {
            v = v8;
          }
        }
        if (c != '*' && c != '>') goto syntax;
        if (v > kMaxSpeed) {
          err = Error::Range;
          goto done;
        }
        f.speed = v;
      } else if (c == '?' || c == 'V') {
        if (count != 0) goto syntax;  // status/version must be the only frame on the line
        f.kind = c == '?' ? FrameKind::Status : FrameKind::Version;
        single = true;
        c = *p++;
        if (c != '*' && c != '>') goto syntax;
      } else if (c == 'X') {
        f.kind = FrameKind::DetachAll;
        c = *p++;
        if (c == ',') {
          f.kind = FrameKind::Detach;
          uint8_t id = 0;
          uint8_t k = 0;
          while ((d = static_cast<uint8_t>(*p - '0')) <= 9 && k < 2) {
            id = static_cast<uint8_t>(id * 10u + d);
            ++p;
            ++k;
          }
          c = *p++;
          if ((c != '*' && c != '>') || k == 0) goto syntax;
          if (!id_to_channel(id, &f.channel)) {
            err = Error::Id;
            goto done;
          }
        } else if (c != '*' && c != '>') {
          goto syntax;
        }
      } else if (c == 'W') {
        f.kind = FrameKind::Watchdog;
        if (*p++ != ',') goto syntax;
        uint32_t v = 0;
        uint8_t k = 0;
        while ((d = static_cast<uint8_t>(*p - '0')) <= 9 && k < 5) {
          v = v * 10u + d;
          ++p;
          ++k;
        }
        c = *p++;
        if ((c != '*' && c != '>') || k == 0) goto syntax;
        if (v > kMaxMillis) {
          err = Error::Range;
          goto done;
        }
        f.value = static_cast<uint16_t>(v);
      } else {
        goto syntax;
      }
      if (c == '*') {
        // two hex digits, the XOR of the bytes between '<' and '*', then '>'
        uint8_t x = 0;
        for (const uint8_t* q = body; q != p - 1; ++q) x = static_cast<uint8_t>(x ^ *q);
        const uint8_t h1 = hex(*p++);
        if (h1 == 0xFF) goto syntax;
        const uint8_t h2 = hex(*p++);
        if (h2 == 0xFF) goto syntax;
        if (*p++ != '>') goto syntax;
        if (static_cast<uint8_t>((h1 << 4) | h2) != x) {
          err = Error::Checksum;
          goto done;
        }
      }
      *out++ = f;
      ++count;
    } else if (c == ' ' || c == '\t') {
      continue;
    } else if (c == '\r') {
      if (p != end) goto syntax;  // a CR is allowed only right before the LF (p: the real byte after it)
      goto done;
    } else if (p > end) {
      goto done;  // the sentinel, outside a frame
    } else {
      goto syntax;
    }
  }
syntax:
  if (p > end) {
    *open = true;
  } else {
    err = Error::Syntax;
  }
done:
  *n_frames = count;
  return err;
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
