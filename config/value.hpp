// A configuration value and its text forms: canonical formatting (for the hash, the
// docs and --print-config) and parsing of a --set value by the key's schema type.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <variant>

#include "config/schema.hpp"

namespace scooter::config {

// Holds the alternative of the key's ValueType (bool, int64_t, double, std::string).
using Value = std::variant<bool, int64_t, double, std::string>;

Value default_value(const KeySpec& spec);

// Shortest text that reads back to the same double, always with a '.' or an exponent
// so that TOML reads it as a float: 50 -> "50.0", 0.2 -> "0.2".
std::string format_double(double value);
// Shortest text that reads back to the same double, for people: 1000 -> "1000".
std::string format_number(double value);
// Decimal, or 0x-prefixed upper-case hex padded to three digits (CAN IDs).
std::string format_int(int64_t value, bool hex);
// A TOML basic string literal with the escapes TOML needs.
std::string quote_toml(std::string_view text);
// The value as a TOML literal, per the key's formatting (hex integers, quoted strings).
std::string format_toml(const KeySpec& spec, const Value& value);

// Parses a --set value by the key's type: bool true|false|1|0, integers in decimal or
// 0x hex, numbers, strings as they are (an enclosing pair of double quotes is removed).
// nullopt when the text is not of the type; the range is not checked here.
std::optional<Value> parse_value_text(const KeySpec& spec, std::string_view text);

// True when the value lies in the key's range or allowed forms (the type must match).
bool in_range(const KeySpec& spec, const Value& value);

}  // namespace scooter::config
