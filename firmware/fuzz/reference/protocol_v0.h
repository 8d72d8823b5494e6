// The parser as it was before the per-byte rewrite (kept for the differential fuzz target only).
// Streaming parser of the telearm serial protocol v1 (docs/protocol.md), one byte at a time.
// Portable C++ (no AVR headers). It stages the frames of one line; the caller applies them at the LF
// only when the whole line was valid (a line is a batch).
#pragma once
#include <stdint.h>

namespace telearm_reference {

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
  static constexpr uint16_t kMaxLineBytes = 255;  // "A line longer than 255 bytes (before its LF)"

  enum class Result : uint8_t { Pending, Empty, Batch, Failed };

  // ids[i] is the protocol id of channel i.
  Parser(const uint8_t* ids, uint8_t n_ids);

  // Feed one byte. Returns Pending until an LF arrives; then Empty (blank line: no reply),
  // Batch (frames() holds count() valid frames) or Failed (error() names the first fault).
  Result feed(uint8_t byte);

  // The result of the line that the last LF ended (valid until the next line stages a frame).
  const Frame* frames() const { return frames_; }
  uint8_t count() const { return done_count_; }
  Error error() const { return done_error_; }

 private:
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

  void reset_line();
  void fail(Error e);
  bool id_to_channel(uint32_t id, uint8_t* channel) const;
  // Ends the body at '*' or '>' (number field checks done by the caller). Returns false on error.
  void end_body(uint8_t byte);
  void finish_frame();
  static int8_t hex(uint8_t c);

  const uint8_t* ids_;
  uint8_t n_ids_;

  Frame frames_[kMaxFrames];
  uint8_t count_;  // frames staged on the current line
  Error error_;    // first error of the current line
  uint8_t done_count_;
  Error done_error_;
  St st_;
  uint16_t length_;
  bool single_on_line_;  // a status/version frame is staged

  // the frame being parsed
  Frame cur_;
  uint32_t num_;     // digits of the current number field
  uint8_t digits_;   // how many digits it has
  uint8_t xor_;      // XOR of the body bytes so far
  bool in_body_;     // bytes still go into xor_
  uint8_t sum_;      // checksum as received
  uint8_t sum_digits_;
};

// Small formatting helpers shared by the firmware and tests: they write into buf and return the
// number of chars written (no terminating NUL).
uint8_t format_uint(char* buf, uint16_t v);
uint8_t format_tenths(char* buf, uint16_t tenths);  // 905 -> "90.5"

}  // namespace telearm
