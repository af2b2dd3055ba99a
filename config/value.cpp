// Formatting and parsing of configuration values (see value.hpp).
#include "config/value.hpp"

#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <system_error>
#include <type_traits>

namespace scooter::config {

Value default_value(const KeySpec& spec) {
  switch (spec.type) {
    case ValueType::kBool:
      return spec.bool_default;
    case ValueType::kInt:
      return spec.int_default;
    case ValueType::kDouble:
      return spec.double_default;
    case ValueType::kString:
      return std::string(spec.string_default);
  }
  return {};
}

std::string format_double(double value) {
  if (std::isnan(value)) return "nan";
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  char buffer[64];
  // Whole numbers in plain notation (100000.0, not 1e+05); anything else shortest.
  const bool whole = value == std::trunc(value) && std::fabs(value) < 1e15;
  const auto [end, ec] =
      whole ? std::to_chars(buffer, buffer + sizeof buffer, value, std::chars_format::fixed, 0)
            : std::to_chars(buffer, buffer + sizeof buffer, value);
  std::string text(buffer, ec == std::errc() ? end : buffer);
  if (text.find_first_of(".e") == std::string::npos) text += ".0";
  return text;
}

std::string format_number(double value) {
  std::string text = format_double(value);
  if (text.size() > 2 && text.compare(text.size() - 2, 2, ".0") == 0) text.resize(text.size() - 2);
  return text;
}

std::string format_int(int64_t value, bool hex) {
  if (!hex || value < 0) return std::to_string(value);
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "0x%03llX", static_cast<unsigned long long>(value));
  return buffer;
}

std::string quote_toml(std::string_view text) {
  std::string out = "\"";
  for (const char c : text) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      case '\r':
        out += "\\r";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20 || c == 0x7F) {
          char buffer[8];
          std::snprintf(buffer, sizeof buffer, "\\u%04X", static_cast<unsigned>(c));
          out += buffer;
        } else {
          out += c;
        }
    }
  }
  out += '"';
  return out;
}

std::string format_toml(const KeySpec& spec, const Value& value) {
  return std::visit(
      [&](const auto& v) -> std::string {
        using T = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<T, bool>) {
          return v ? "true" : "false";
        } else if constexpr (std::is_same_v<T, int64_t>) {
          return format_int(v, spec.hex);
        } else if constexpr (std::is_same_v<T, double>) {
          return format_double(v);
        } else {
          return quote_toml(v);
        }
      },
      value);
}

namespace {

std::optional<int64_t> parse_int(std::string_view text) {
  bool negative = false;
  if (!text.empty() && (text.front() == '-' || text.front() == '+')) {
    negative = text.front() == '-';
    text.remove_prefix(1);
  }
  int base = 10;
  if (text.size() > 2 && text[0] == '0' && (text[1] == 'x' || text[1] == 'X')) {
    base = 16;
    text.remove_prefix(2);
  }
  if (text.empty()) return std::nullopt;
  uint64_t magnitude = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), magnitude, base);
  if (ec != std::errc() || end != text.data() + text.size()) return std::nullopt;
  if (magnitude > static_cast<uint64_t>(INT64_MAX) + (negative ? 1 : 0)) return std::nullopt;
  return negative ? static_cast<int64_t>(0 - magnitude) : static_cast<int64_t>(magnitude);
}

std::optional<double> parse_double(std::string_view text) {
  if (!text.empty() && text.front() == '+') text.remove_prefix(1);
  if (text.empty()) return std::nullopt;
  double value = 0.0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec != std::errc() || end != text.data() + text.size()) return std::nullopt;
  return value;
}

}  // namespace

std::optional<Value> parse_value_text(const KeySpec& spec, std::string_view text) {
  // Built in place: moving a temporary Value into the optional trips GCC 12's
  // -Wmaybe-uninitialized under ASan (a false positive about the string alternative).
  std::optional<Value> out;
  switch (spec.type) {
    case ValueType::kBool:
      if (text == "true" || text == "1") out.emplace(std::in_place_type<bool>, true);
      if (text == "false" || text == "0") out.emplace(std::in_place_type<bool>, false);
      break;
    case ValueType::kInt:
      if (auto v = parse_int(text)) out.emplace(std::in_place_type<int64_t>, *v);
      break;
    case ValueType::kDouble:
      if (auto v = parse_double(text)) out.emplace(std::in_place_type<double>, *v);
      break;
    case ValueType::kString:
      if (text.size() >= 2 && text.front() == '"' && text.back() == '"') {
        text = text.substr(1, text.size() - 2);
      }
      out.emplace(std::in_place_type<std::string>, text);
      break;
  }
  return out;
}

bool in_range(const KeySpec& spec, const Value& value) {
  switch (spec.type) {
    case ValueType::kBool:
      return std::holds_alternative<bool>(value);
    case ValueType::kInt: {
      const auto* v = std::get_if<int64_t>(&value);
      return v != nullptr && *v >= spec.int_min && *v <= spec.int_max;
    }
    case ValueType::kDouble: {
      const auto* v = std::get_if<double>(&value);
      // Written so that NaN is out of every range.
      return v != nullptr && *v >= spec.double_min && *v <= spec.double_max;
    }
    case ValueType::kString: {
      const auto* v = std::get_if<std::string>(&value);
      return v != nullptr && string_acceptable(spec, *v);
    }
  }
  return false;
}

}  // namespace scooter::config
