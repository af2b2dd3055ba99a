// The configuration schema: every key the daemon knows, with its type, default, unit,
// range, whether SIGHUP may reload it and a one-line description (DESIGN.md section 8).
// The table itself lives in schema.cpp; adding a key is one line there.
#pragma once

#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <string_view>

namespace scooter::config {

enum class ValueType : uint8_t { kBool, kInt, kDouble, kString };

const char* to_string(ValueType type);

// Whether a running daemon may take a new value on SIGHUP, or only at start-up.
enum class Reload : uint8_t { kRestart, kSighup };

// Checks a string value whose syntax an allowed-forms list cannot say (GPIO lines,
// socket paths); true when the value is acceptable. Paired with the text that says what
// it accepts.
using StringCheck = bool (*)(std::string_view value);

// One key. Build entries with boolean(), integer(), real() and text() below.
struct KeySpec {
  std::string_view key;  // "section.name"
  ValueType type = ValueType::kBool;
  bool bool_default = false;
  int64_t int_default = 0;
  int64_t int_min = 0;
  int64_t int_max = 0;
  double double_default = 0.0;
  double double_min = 0.0;
  double double_max = 0.0;
  std::string_view string_default;
  // Strings: '|'-separated allowed forms; empty = any string. A form "scheme:WORD"
  // (WORD in capitals) stands for "scheme:" followed by any non-empty text.
  std::string_view allowed;
  StringCheck check = nullptr;
  std::string_view check_expects;  // what check accepts, for messages and docs
  std::string_view unit;           // "ms", "deg", "m/s", ...; empty for none
  Reload reload = Reload::kRestart;
  bool hex = false;  // integers shown as 0x... in docs and generated files
  std::string_view description;

  // Modifiers for the table: integer(...).as_hex(), text(...).checked(&fn, "what").
  constexpr KeySpec as_hex() const {
    KeySpec copy = *this;
    copy.hex = true;
    return copy;
  }
  constexpr KeySpec checked(StringCheck fn, std::string_view expects) const {
    KeySpec copy = *this;
    copy.check = fn;
    copy.check_expects = expects;
    return copy;
  }

  std::string_view section() const { return key.substr(0, key.find('.')); }
  std::string_view name() const { return key.substr(key.find('.') + 1); }
};

constexpr KeySpec boolean(std::string_view key, bool def, Reload reload,
                          std::string_view description) {
  KeySpec spec;
  spec.key = key;
  spec.type = ValueType::kBool;
  spec.bool_default = def;
  spec.reload = reload;
  spec.description = description;
  return spec;
}

constexpr KeySpec integer(std::string_view key, int64_t def, int64_t min, int64_t max,
                          std::string_view unit, Reload reload, std::string_view description) {
  KeySpec spec;
  spec.key = key;
  spec.type = ValueType::kInt;
  spec.int_default = def;
  spec.int_min = min;
  spec.int_max = max;
  spec.unit = unit;
  spec.reload = reload;
  spec.description = description;
  return spec;
}

constexpr KeySpec real(std::string_view key, double def, double min, double max,
                       std::string_view unit, Reload reload, std::string_view description) {
  KeySpec spec;
  spec.key = key;
  spec.type = ValueType::kDouble;
  spec.double_default = def;
  spec.double_min = min;
  spec.double_max = max;
  spec.unit = unit;
  spec.reload = reload;
  spec.description = description;
  return spec;
}

constexpr KeySpec text(std::string_view key, std::string_view def, std::string_view allowed,
                       Reload reload, std::string_view description) {
  KeySpec spec;
  spec.key = key;
  spec.type = ValueType::kString;
  spec.string_default = def;
  spec.allowed = allowed;
  spec.reload = reload;
  spec.description = description;
  return spec;
}

// A short introduction to one section, for the generated documentation.
struct SectionSpec {
  std::string_view name;
  std::string_view description;
};

// Every key, in documentation order (grouped by section).
std::span<const KeySpec> schema();
// Every section, in documentation order.
std::span<const SectionSpec> sections();

// The key's entry, or nullptr when the schema has no such key.
const KeySpec* find_key(std::string_view key);
// Position of the key in schema(), or nullopt.
std::optional<size_t> key_index(std::string_view key);

// The known key a misspelt one most probably meant ("rt.prio" -> "rt.priority"), or empty
// when nothing is close.
std::string_view suggest_key(std::string_view unknown);
// Likewise for a section name ("stero" -> "stereo").
std::string_view suggest_section(std::string_view unknown);

// True when a string value matches the key's allowed forms and passes its check.
bool string_acceptable(const KeySpec& spec, std::string_view value);
// What a key accepts, for messages: "an integer in [0, 99]", "one of GREY, YUYV, MJPG".
std::string expectation(const KeySpec& spec);
// The same, saying the type first where expectation() does not: "a string: one of ...".
std::string typed_expectation(const KeySpec& spec);
// The range column of the docs: "[0, 99]", "GREY \| YUYV \| MJPG" (unescaped here).
std::string range_text(const KeySpec& spec);

// Relations between keys that single-key ranges cannot express, checked after all
// sources are merged.
struct KeyOrder {
  std::string_view lower;  // must be strictly less than upper
  std::string_view upper;
};
std::span<const KeyOrder> key_orders();
// Keys of one type whose values must all differ (the CAN IDs, the GPIO lines), except
// for a value that means "not used" ("none").
struct DistinctKeys {
  std::span<const std::string_view> keys;
  std::string_view unused;  // a string value exempt from the rule; empty for none
};
std::span<const DistinctKeys> distinct_keys();

// A GPIO line as the config names it: "CHIP:OFFSET" (e.g. "gpiochip0:17") or "none".
struct GpioLineSpec {
  std::string chip;
  unsigned offset = 0;
};
// nullopt for "none"; throws std::invalid_argument for anything malformed (the loader
// has already rejected those, so callers of a loaded Config never see it throw).
std::optional<GpioLineSpec> parse_gpio_line(std::string_view value);
// StringChecks used by the table.
bool is_gpio_line(std::string_view value);
bool is_socket_path(std::string_view value);  // non-empty, fits sockaddr_un::sun_path
bool is_not_empty(std::string_view value);

}  // namespace scooter::config
