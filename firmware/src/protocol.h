// Parser of the telearm serial protocol v1 (docs/protocol.md). Portable C++ (no AVR headers).
// Bytes are fed one at a time, but a line is a batch (its frames are applied together at its LF, and only
// when all of it was valid), so the parser only stores each byte and reads the whole line in one pass at
// its LF: a store a byte, and one tight pass with the state in registers, costs less on the AVR than a
// state machine stepped per byte (a call, a dispatch and a dozen member loads and stores a byte).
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
  // Batch (frames() holds count() valid frames) or Failed (error() names the first fault in byte order).
  // Inline: every byte but the LF is one store.
  Result feed(uint8_t c) {
    if (c == '\n') return end_line();
    if (length_ < kMaxLineBytes) {
      buf_[length_++] = c;
    } else if (!overlong_) {
      too_long();
    }
    return Result::Pending;
  }

  // The result of the line that the last LF ended (valid until the next LF).
  const Frame* frames() const { return frames_; }
  uint8_t count() const { return done_count_; }
  Error error() const { return done_error_; }

 private:
  // Reads buf_[0, n) into frames_ (*n_frames of them): the first error in byte order, or None. *open:
  // the bytes end inside a frame (no error there yet: an LF makes it SYNTAX, a 256th byte LENGTH).
  Error parse(uint8_t n, bool* open, uint8_t* n_frames);
  bool id_to_channel(uint8_t id, uint8_t* channel) const;
  void too_long();
  Result end_line();

  uint8_t length_;  // bytes of the current line in buf_ (at most kMaxLineBytes)
  bool overlong_;   // a 256th byte came: the line's error is in error_
  Error error_;

  const uint8_t* ids_;
  uint8_t n_ids_;

  uint8_t done_count_;
  Error done_error_;

  Frame frames_[kMaxFrames];
  uint8_t buf_[kMaxLineBytes + 1];  // the line, and a sentinel after it that no rule accepts
};

// Small formatting helpers shared by the firmware and tests: they write into buf and return the
// number of chars written (no terminating NUL).
uint8_t format_uint(char* buf, uint16_t v);
uint8_t format_tenths(char* buf, uint16_t tenths);  // 905 -> "90.5"

}  // namespace telearm
