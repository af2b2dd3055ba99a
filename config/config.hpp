// The effective configuration: one typed value per schema key, where each came from,
// a stable hash for the start-up log, --print-config output, and the diff that decides
// whether SIGHUP may apply a new file.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "config/schema.hpp"
#include "config/value.hpp"

namespace scooter::config {

// Where a value came from.
struct Origin {
  enum class Kind : uint8_t { kDefault, kFile, kDropIn, kSet };
  Kind kind = Kind::kDefault;
  std::string file;  // the file; for kSet the argument "KEY=VALUE"
  int line = 0;      // 1-based; 0 when unknown

  // "default", "config/scooterd.toml:12", "drop-in d/10-lab.toml:3", "--set rt.cpu=1".
  std::string describe() const;
};

// Start-up only: getters look the key up by name, which is not for the real-time path
// (read what the loop needs into plain members once).
class Config {
 public:
  // Every key at its schema default.
  Config();

  // Typed getters. A key that is not in the schema, or asked for as another type, is a
  // programming error: std::logic_error.
  bool get_bool(std::string_view key) const;
  int64_t get_int(std::string_view key) const;
  double get_double(std::string_view key) const;
  const std::string& get_string(std::string_view key) const;

  const Value& value(std::string_view key) const;
  const Origin& origin(std::string_view key) const;

  // Sets one value. Throws ConfigError naming origin and key when the key is unknown
  // (with a suggestion), the value has the wrong type or is out of range. An integer is
  // accepted for a double key.
  void set(std::string_view key, Value value, const Origin& origin);

  // Checks the relations between keys (schema key_orders(), distinct_keys()); throws
  // ConfigError naming the origin of the offending value. The loader calls it last.
  void validate() const;

  // "section.name = literal\n" for every key in schema order: what the hash covers.
  std::string canonical_text() const;
  // FNV-1a 64 of canonical_text(); the same values give the same hash, origins aside.
  uint64_t hash() const;
  std::string hash_hex() const;  // 16 lower-case hex digits

  // The effective configuration as a TOML file (for --print-config), each value with
  // a comment saying where it came from. Loading it gives the same hash.
  std::string to_toml() const;

  // Same values (origins aside).
  bool same_values(const Config& other) const;

 private:
  struct Entry {
    Value value;
    Origin origin;
  };
  const Entry& entry(std::string_view key, ValueType wanted) const;

  std::vector<Entry> entries_;  // aligned with schema()
};

// One key whose value differs between two configs.
struct ConfigChange {
  std::string_view key;
  std::string before;  // TOML literals
  std::string after;
  Reload reload = Reload::kRestart;
};

struct ConfigDiff {
  std::vector<ConfigChange> changes;  // in schema order

  bool empty() const { return changes.empty(); }
  // True when SIGHUP may apply it: every changed key is reloadable.
  bool reloadable() const;
  // The changed keys that need a restart; SIGHUP refuses the new config when not empty.
  std::vector<std::string_view> restart_keys() const;
  std::vector<std::string_view> reloadable_keys() const;
  // "rt.priority 80 -> 10 (needs restart), log.level "info" -> "debug"" for the log.
  std::string describe() const;
};

// What changes going from before to after.
ConfigDiff diff(const Config& before, const Config& after);

}  // namespace scooter::config
