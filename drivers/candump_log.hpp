// One line of a candump log file (`candump -L`, as can-utils writes it and canplayer -I and
// log2asc read it): "(0000000012.050000) can0 110#0011223344556677 R". Seconds and
// microseconds of the frame's time stamp, the interface, the ID (3 hex digits standard,
// 8 extended), the data bytes in hex, and candump -x's direction mark (R received, T sent).
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

#include "drivers/can_bus.hpp"

namespace scooter::drivers {

enum class CanDirection : uint8_t { kRx, kTx };

// The longest line format_candump_line writes, without the newline.
inline constexpr size_t kCandumpLineMax = 96;

// Writes one line (no newline) into out; returns its length. Time stamps below zero are
// written as zero; the time stamp keeps microseconds (nanoseconds are truncated). An ID above
// 0x7FF is written as an extended ID (8 digits). interface longer than 32 characters is cut.
size_t format_candump_line(const CanFrame& frame, CanDirection direction,
                           std::string_view interface, char (&out)[kCandumpLineMax]);

struct CandumpRecord {
  CanFrame frame;                              // timestamp_ns from the line (microseconds * 1000)
  CanDirection direction = CanDirection::kRx;  // a line without a mark is a received frame
  std::string interface;
};

// Parses one line (without its newline). False with what was wrong and what was expected in
// error; out is then unspecified.
bool parse_candump_line(std::string_view line, CandumpRecord& out, std::string* error);

}  // namespace scooter::drivers
