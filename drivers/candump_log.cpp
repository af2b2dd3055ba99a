// candump log lines (see candump_log.hpp).
#include "drivers/candump_log.hpp"

#include <algorithm>
#include <cstdio>

namespace scooter::drivers {
namespace {

constexpr char kHex[] = "0123456789ABCDEF";

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

bool all_digits(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

bool fail(std::string* error, const std::string& what) {
  if (error != nullptr) *error = what;
  return false;
}

}  // namespace

size_t format_candump_line(const CanFrame& frame, CanDirection direction,
                           std::string_view interface, char (&out)[kCandumpLineMax]) {
  const int64_t ns = std::max<int64_t>(0, frame.timestamp_ns);
  const long long seconds = ns / 1'000'000'000;
  const long long micros = (ns % 1'000'000'000) / 1000;
  const int name_len = static_cast<int>(std::min<size_t>(interface.size(), 32));
  const bool extended = frame.id > 0x7FF;
  int n = std::snprintf(
      out, sizeof(out), extended ? "(%010lld.%06lld) %.*s %08X#" : "(%010lld.%06lld) %.*s %03X#",
      seconds, micros, name_len, interface.data(), static_cast<unsigned>(frame.id & 0x1FFFFFFFu));
  const size_t dlc = std::min<size_t>(frame.dlc, frame.data.size());
  size_t len = static_cast<size_t>(std::max(n, 0));
  for (size_t i = 0; i < dlc; ++i) {
    out[len++] = kHex[frame.data[i] >> 4];
    out[len++] = kHex[frame.data[i] & 0xF];
  }
  out[len++] = ' ';
  out[len++] = direction == CanDirection::kTx ? 'T' : 'R';
  out[len] = '\0';
  return len;
}

bool parse_candump_line(std::string_view line, CandumpRecord& out, std::string* error) {
  // (SECONDS.MICROS)
  if (line.empty() || line.front() != '(') {
    return fail(error, "expected '(' and a time stamp (SECONDS.MICROSECONDS) at the start");
  }
  const size_t close = line.find(')');
  const size_t dot = line.find('.');
  if (close == std::string_view::npos || dot == std::string_view::npos || dot > close) {
    return fail(error, "expected a time stamp (SECONDS.MICROSECONDS) in parentheses");
  }
  const std::string_view sec = line.substr(1, dot - 1);
  const std::string_view usec = line.substr(dot + 1, close - dot - 1);
  if (!all_digits(sec) || sec.size() > 12 || !all_digits(usec) || usec.size() != 6) {
    return fail(error, "bad time stamp '" + std::string(line.substr(0, close + 1)) +
                           "': expected (SECONDS.MICROSECONDS) with 6 digits of microseconds");
  }
  const int64_t seconds = std::stoll(std::string(sec));
  const int64_t micros = std::stoll(std::string(usec));
  out.frame.timestamp_ns = seconds * 1'000'000'000 + micros * 1000;

  // " IFACE "
  std::string_view rest = line.substr(close + 1);
  if (rest.size() < 2 || rest.front() != ' ') {
    return fail(error, "expected a space and the interface name after the time stamp");
  }
  rest.remove_prefix(1);
  const size_t space = rest.find(' ');
  if (space == 0 || space == std::string_view::npos) {
    return fail(error, "expected the interface name and then the frame (ID#DATA)");
  }
  out.interface = std::string(rest.substr(0, space));
  rest.remove_prefix(space + 1);

  // ID#DATA [R|T]
  const size_t end = rest.find(' ');
  const std::string_view frame = rest.substr(0, end);
  out.direction = CanDirection::kRx;
  if (end != std::string_view::npos) {
    const std::string_view mark = rest.substr(end + 1);
    if (mark == "R") {
      out.direction = CanDirection::kRx;
    } else if (mark == "T") {
      out.direction = CanDirection::kTx;
    } else {
      return fail(error, "bad direction mark '" + std::string(mark) +
                             "' after the frame: expected R (received) or T (sent)");
    }
  }
  const size_t hash = frame.find('#');
  if (hash == std::string_view::npos) return fail(error, "expected a frame ID#DATA");
  const std::string_view id = frame.substr(0, hash);
  const std::string_view data = frame.substr(hash + 1);
  if (id.size() != 3 && id.size() != 8) {
    return fail(error, "bad CAN ID '" + std::string(id) +
                           "': expected 3 hex digits (standard) or 8 (extended)");
  }
  uint32_t value = 0;
  for (char c : id) {
    const int v = hex_value(c);
    if (v < 0) return fail(error, "bad CAN ID '" + std::string(id) + "': not hexadecimal");
    value = value << 4 | static_cast<uint32_t>(v);
  }
  if ((id.size() == 3 && value > 0x7FF) || value > 0x1FFFFFFF) {
    return fail(error, "CAN ID '" + std::string(id) + "' out of range (standard <= 7FF, " +
                           "extended <= 1FFFFFFF)");
  }
  if (!data.empty() && (data.front() == 'R' || data.front() == '#')) {
    return fail(error, "remote and CAN FD frames are not supported: expected ID#DATA");
  }
  if (data.size() % 2 != 0 || data.size() > 16) {
    return fail(error, "bad data '" + std::string(data) +
                           "': expected 0 to 8 bytes as pairs of hex digits");
  }
  out.frame.id = value;
  out.frame.data = {};
  out.frame.dlc = static_cast<uint8_t>(data.size() / 2);
  for (size_t i = 0; i < data.size(); i += 2) {
    const int hi = hex_value(data[i]);
    const int lo = hex_value(data[i + 1]);
    if (hi < 0 || lo < 0) {
      return fail(error, "bad data '" + std::string(data) + "': not hexadecimal");
    }
    out.frame.data[i / 2] = static_cast<uint8_t>(hi << 4 | lo);
  }
  return true;
}

}  // namespace scooter::drivers
