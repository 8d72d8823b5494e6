// Streaming parser of the telearm serial protocol v1 (docs/protocol.md), one byte at a time.
// Portable C++ (no AVR headers). It stages the frames of one line; the caller applies them at the LF
// only when the whole line was valid (a line is a batch).
#pragma once
#include <stdint.h>

namespace telearm {

enum class Error : uint8_t { None = 0, Syntax, Range, Checksum, Id, Length, Full };
const char* error_name(Error e);  // "SYNTAX", ... ("" for None)

enum class FrameKind : uint8_t { Move, Status, Version, Detach, DetachAll, Watchdog };

struct Frame {
  FrameKind kind;
  uint8_t channel;  // channel index (not the id) for Move / Detach
  uint16_t value;   // Move: angle in tenths of a degree; Watchdog: millis
  uint16_t speed;   // Move: degrees per second
};

class Parser {
 public:
  static constexpr uint8_t kMaxFrames = 16;     // "A line holds at most 16 frames."
  static constexpr uint8_t kMaxLineBytes = 255;   // "A line longer than 255 bytes (before its LF)"

  enum class Result : uint8_t { Pending, Empty, Batch, Failed };

  // ids[i] is the protocol id of channel i.
  Parser(const uint8_t* ids, uint8_t n_ids);

  // Feed one byte. Returns Pending until an LF arrives; then Empty (blank line: no reply),
  // Batch (frames() holds count() valid frames) or Failed (error() names the first fault).
  // Inline for the most common byte, a digit inside a number field that has room for it (the same
  // steps feed_slow() takes for it); every other byte goes to feed_slow().
  Result feed(uint8_t c) {
    const uint8_t d = static_cast<uint8_t>(c - '0');
    if (d <= 9 && digits_ < digit_room_ && length_ != kMaxLineBytes) {
      ++length_;
      xor_ = static_cast<uint8_t>(xor_ ^ c);
      ++digits_;
      // only millis (5 digits) can pass kSaturateAbove before a digit: it saturates, still RANGE
      num_ = num_ > kSaturateAbove ? static_cast<uint16_t>(0xFFFFu) : static_cast<uint16_t>(num_ * 10u + d);
      return Result::Pending;
    }
    return feed_slow(c);
  }

  // The result of the line that the last LF ended (valid until the next line stages a frame).
  const Frame* frames() const { return frames_; }
  uint8_t count() const { return done_count_; }
  Error error() const { return done_error_; }

 private:
  static constexpr uint16_t kSaturateAbove = 6500;  // > 6500 before a digit: > 65009, above 60000

  enum class St : uint8_t {
    Between,       // outside a frame
    AfterCr,       // a CR outside a frame: only LF may follow
    Head,          // just after '<'
    Id,            // move id digits
    AngleInt,      // angle integer digits
    AngleFrac,     // after '.', expecting the one decimal
    AngleEnd,      // after the decimal, expecting ','
    Speed,         // speed digits
    Single,        // after '?' or 'V': expecting '*' or '>'
    DetachHead,    // after 'X': ',' '*' or '>'
    DetachId,      // detach id digits
    WatchHead,     // after 'W': expecting ','
    Millis,        // watchdog digits
    Sum,           // checksum hex digits
    Discard,       // error seen: skip to LF
  };

  Result feed_slow(uint8_t c);
  inline Result step(uint8_t c) __attribute__((always_inline));
  // How many digits the number field of state `st` holds (0: not a number field).
  static uint8_t digit_room(St st);
  void reset_line();
  Result end_line();
  void fail(Error e) {
    error_ = e;
    st_ = St::Discard;
  }
  bool id_to_channel(uint8_t id, uint8_t* channel) const;
  // The body ended with '*' (a checksum follows) or '>' (the frame ends).
  void end_body(uint8_t byte);
  void finish_frame();

  // per-byte state first (small offsets from `this` on the AVR), the staged frames last
  St st_;
  uint8_t digit_room_;  // digit_room(st_)
  uint8_t digits_;   // how many digits the current number field has
  uint8_t length_;  // bytes of the current line before its LF (at most kMaxLineBytes)
  uint8_t xor_;      // XOR of every byte since the frame's '<' (body, then '*' and checksum digits)
  uint16_t num_;     // digits of the current number field (millis saturate at 65535)

  const uint8_t* ids_;
  uint8_t n_ids_;

  uint8_t count_;  // frames staged on the current line
  Error error_;    // first error of the current line
  uint8_t done_count_;
  Error done_error_;
  bool single_on_line_;  // a status/version frame is staged

  // the frame being parsed
  Frame cur_;
  uint8_t body_xor_; // XOR of the body, taken at '*'
  uint8_t sum_;      // checksum as received
  uint8_t sum_digits_;

  Frame frames_[kMaxFrames];
};

// Small formatting helpers shared by the firmware and tests: they write into buf and return the
// number of chars written (no terminating NUL).
uint8_t format_uint(char* buf, uint16_t v);
uint8_t format_tenths(char* buf, uint16_t tenths);  // 905 -> "90.5"

}  // namespace telearm
