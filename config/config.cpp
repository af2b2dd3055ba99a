// The effective configuration (see config.hpp).
#include "config/config.hpp"

#include <cinttypes>
#include <cstdio>
#include <stdexcept>

#include "config/config_error.hpp"

namespace scooter::config {
namespace {

const char* held_word(const Value& value) {
  switch (value.index()) {
    case 0:
      return "a bool";
    case 1:
      return "an integer";
    case 2:
      return "a number";
    default:
      return "a string";
  }
}

// FNV-1a, 64 bit (Fowler, Noll, Vo): offset basis and prime from the reference.
uint64_t fnv1a64(std::string_view text) {
  uint64_t hash = 0xcbf29ce484222325ULL;
  for (const char c : text) {
    hash ^= static_cast<unsigned char>(c);
    hash *= 0x100000001b3ULL;
  }
  return hash;
}

}  // namespace

ConfigError::ConfigError(std::string file, int line, std::string key, const std::string& detail)
    : std::runtime_error(file + (line > 0 ? ":" + std::to_string(line) : std::string()) + ": " +
                         detail),
      file_(std::move(file)),
      line_(line),
      key_(std::move(key)) {}

std::string Origin::describe() const {
  switch (kind) {
    case Kind::kDefault:
      return "default";
    case Kind::kFile:
      return line > 0 ? file + ":" + std::to_string(line) : file;
    case Kind::kDropIn:
      return "drop-in " + (line > 0 ? file + ":" + std::to_string(line) : file);
    case Kind::kSet:
      return "--set " + file;
  }
  return {};
}

Config::Config() {
  const auto keys = schema();
  entries_.reserve(keys.size());
  for (const KeySpec& spec : keys) entries_.push_back({default_value(spec), Origin{}});
}

const Config::Entry& Config::entry(std::string_view key, ValueType wanted) const {
  const auto index = key_index(key);
  if (!index) {
    throw std::logic_error("config: key '" + std::string(key) + "' is not in the schema");
  }
  const KeySpec& spec = schema()[*index];
  if (spec.type != wanted) {
    throw std::logic_error("config: key '" + std::string(key) + "' is " + to_string(spec.type) +
                           ", asked for as " + to_string(wanted));
  }
  return entries_[*index];
}

bool Config::get_bool(std::string_view key) const {
  return std::get<bool>(entry(key, ValueType::kBool).value);
}
int64_t Config::get_int(std::string_view key) const {
  return std::get<int64_t>(entry(key, ValueType::kInt).value);
}
double Config::get_double(std::string_view key) const {
  return std::get<double>(entry(key, ValueType::kDouble).value);
}
const std::string& Config::get_string(std::string_view key) const {
  return std::get<std::string>(entry(key, ValueType::kString).value);
}

const Value& Config::value(std::string_view key) const {
  const auto index = key_index(key);
  if (!index) {
    throw std::logic_error("config: key '" + std::string(key) + "' is not in the schema");
  }
  return entries_[*index].value;
}

const Origin& Config::origin(std::string_view key) const {
  const auto index = key_index(key);
  if (!index) {
    throw std::logic_error("config: key '" + std::string(key) + "' is not in the schema");
  }
  return entries_[*index].origin;
}

void Config::set(std::string_view key, Value value, const Origin& origin) {
  // A --set has no file line; its "file" is the argument itself.
  const std::string where = origin.kind == Origin::Kind::kSet       ? "--set " + origin.file
                            : origin.kind == Origin::Kind::kDefault ? std::string("default")
                                                                    : origin.file;
  const auto index = key_index(key);
  if (!index) {
    std::string detail = "key '" + std::string(key) + "' is unknown";
    const std::string_view suggestion = suggest_key(key);
    if (!suggestion.empty()) detail += " (did you mean '" + std::string(suggestion) + "'?)";
    throw ConfigError(where, origin.line, std::string(key), detail);
  }
  const KeySpec& spec = schema()[*index];
  if (spec.type == ValueType::kDouble && std::holds_alternative<int64_t>(value)) {
    value = static_cast<double>(std::get<int64_t>(value));
  }
  const bool type_ok = (spec.type == ValueType::kBool && value.index() == 0) ||
                       (spec.type == ValueType::kInt && value.index() == 1) ||
                       (spec.type == ValueType::kDouble && value.index() == 2) ||
                       (spec.type == ValueType::kString && value.index() == 3);
  if (!type_ok) {
    throw ConfigError(where, origin.line, std::string(key),
                      "key '" + std::string(key) + "' has the wrong type: expected " +
                          typed_expectation(spec) + ", found " + held_word(value));
  }
  if (!in_range(spec, value)) {
    const bool is_string = spec.type == ValueType::kString;
    throw ConfigError(where, origin.line, std::string(key),
                      "key '" + std::string(key) + "' = " + format_toml(spec, value) +
                          (is_string ? " is not allowed" : " is out of range") + ": expected " +
                          expectation(spec));
  }
  entries_[*index] = {std::move(value), origin};
}

void Config::validate() const {
  const auto keys = schema();
  auto fail = [&](size_t index, const std::string& detail) {
    const Origin& o = entries_[index].origin;
    const std::string where = o.kind == Origin::Kind::kSet       ? "--set " + o.file
                              : o.kind == Origin::Kind::kDefault ? std::string("default")
                                                                 : o.file;
    throw ConfigError(where, o.line, std::string(keys[index].key), detail);
  };
  // The later of two conflicting values is the one to blame; a default never is.
  auto blame = [&](size_t a, size_t b) {
    return entries_[a].origin.kind == Origin::Kind::kDefault ? b : a;
  };
  for (const KeyOrder& order : key_orders()) {
    const size_t lo = *key_index(order.lower);
    const size_t hi = *key_index(order.upper);
    const std::string lo_text = format_toml(keys[lo], entries_[lo].value);
    const std::string hi_text = format_toml(keys[hi], entries_[hi].value);
    const bool ok = std::visit(
        [](const auto& a, const auto& b) {
          using A = std::decay_t<decltype(a)>;
          using B = std::decay_t<decltype(b)>;
          if constexpr (std::is_same_v<A, B> && !std::is_same_v<A, bool>) {
            return a < b;
          } else {
            return false;
          }
        },
        entries_[lo].value, entries_[hi].value);
    if (!ok) {
      fail(blame(hi, lo), "key '" + std::string(order.lower) + "' = " + lo_text +
                              " must be less than '" + std::string(order.upper) + "' = " + hi_text +
                              " (" + entries_[lo].origin.describe() + " and " +
                              entries_[hi].origin.describe() + ")");
    }
  }
  for (const DistinctKeys& group : distinct_keys()) {
    const auto names = group.keys;
    for (size_t i = 0; i < names.size(); ++i) {
      const size_t a = *key_index(names[i]);
      const auto* text = std::get_if<std::string>(&entries_[a].value);
      if (text != nullptr && !group.unused.empty() && *text == group.unused) continue;
      for (size_t j = i + 1; j < names.size(); ++j) {
        const size_t b = *key_index(names[j]);
        if (entries_[a].value != entries_[b].value) continue;
        fail(blame(b, a), "keys '" + std::string(names[i]) + "' and '" + std::string(names[j]) +
                              "' are both " + format_toml(keys[a], entries_[a].value) + " (" +
                              entries_[a].origin.describe() + " and " +
                              entries_[b].origin.describe() + "): expected different values");
      }
    }
  }
}

std::string Config::canonical_text() const {
  std::string text;
  const auto keys = schema();
  for (size_t i = 0; i < keys.size(); ++i) {
    text += keys[i].key;
    text += " = ";
    text += format_toml(keys[i], entries_[i].value);
    text += '\n';
  }
  return text;
}

uint64_t Config::hash() const {
  return fnv1a64(canonical_text());
}

std::string Config::hash_hex() const {
  char buffer[20];
  std::snprintf(buffer, sizeof buffer, "%016" PRIx64, hash());
  return buffer;
}

std::string Config::to_toml() const {
  std::string out = "# scooterd effective configuration, hash " + hash_hex() + "\n";
  out += "# Each value is followed by where it came from.\n";
  std::string_view section;
  const auto keys = schema();
  for (size_t i = 0; i < keys.size(); ++i) {
    if (keys[i].section() != section) {
      section = keys[i].section();
      out += "\n[" + std::string(section) + "]\n";
    }
    out += std::string(keys[i].name()) + " = " + format_toml(keys[i], entries_[i].value) + "  # " +
           entries_[i].origin.describe() + "\n";
  }
  return out;
}

bool Config::same_values(const Config& other) const {
  for (size_t i = 0; i < entries_.size(); ++i) {
    if (entries_[i].value != other.entries_[i].value) return false;
  }
  return true;
}

bool ConfigDiff::reloadable() const {
  for (const ConfigChange& change : changes) {
    if (change.reload != Reload::kSighup) return false;
  }
  return true;
}

std::vector<std::string_view> ConfigDiff::restart_keys() const {
  std::vector<std::string_view> keys;
  for (const ConfigChange& change : changes) {
    if (change.reload != Reload::kSighup) keys.push_back(change.key);
  }
  return keys;
}

std::vector<std::string_view> ConfigDiff::reloadable_keys() const {
  std::vector<std::string_view> keys;
  for (const ConfigChange& change : changes) {
    if (change.reload == Reload::kSighup) keys.push_back(change.key);
  }
  return keys;
}

std::string ConfigDiff::describe() const {
  std::string out;
  for (const ConfigChange& change : changes) {
    if (!out.empty()) out += ", ";
    out += std::string(change.key) + " " + change.before + " -> " + change.after;
    if (change.reload != Reload::kSighup) out += " (needs restart)";
  }
  return out.empty() ? "no changes" : out;
}

ConfigDiff diff(const Config& before, const Config& after) {
  ConfigDiff result;
  for (const KeySpec& spec : schema()) {
    const Value& a = before.value(spec.key);
    const Value& b = after.value(spec.key);
    if (a != b) {
      result.changes.push_back({spec.key, format_toml(spec, a), format_toml(spec, b), spec.reload});
    }
  }
  return result;
}

}  // namespace scooter::config
