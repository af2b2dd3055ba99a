// Loading the configuration (DESIGN.md section 8): the TOML file, then its drop-ins
// <file>.d/*.toml in name order, then --set KEY=VALUE overrides; each later source wins.
// Every problem is a ConfigError naming file, line and key (the daemon exits 78).
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "config/config.hpp"
#include "config/config_error.hpp"

namespace scooter::config {

inline constexpr std::string_view kDefaultConfigFile = "/etc/scooterd/scooterd.toml";

struct ConfigSources {
  std::optional<std::filesystem::path> file;  // none: schema defaults, then overrides
  bool drop_ins = true;                       // read <file>.d/*.toml
  std::vector<std::string> overrides;         // "KEY=VALUE", applied in order
};

// Loads and validates; throws ConfigError on the first problem in source order.
Config load_config(const ConfigSources& sources);
Config load_config(const std::filesystem::path& file,
                   const std::vector<std::string>& overrides = {});

// SIGHUP: loads the sources again and decides whether the running daemon may switch.
// A new config that does not validate, or that changes a key marked Reload::kRestart,
// is refused and `config` stays the running one; `reason` says why, for the log.
struct ReloadDecision {
  bool accepted = false;
  Config config;    // the config to run with from now on
  ConfigDiff diff;  // running -> loaded (empty when the load failed)
  std::string reason;
};
ReloadDecision decide_reload(const Config& running, const ConfigSources& sources);

// The drop-ins of a file: regular files <file>.d/*.toml (not hidden), sorted by name.
// None when the directory does not exist; ConfigError when it cannot be read.
std::vector<std::filesystem::path> drop_in_files(const std::filesystem::path& file);

// The steps load_config() is made of, for callers that combine sources differently
// (tests, the simulator). None of them calls Config::validate().
void apply_toml_file(Config& config, const std::filesystem::path& file,
                     Origin::Kind kind = Origin::Kind::kFile);
// source_name stands for the file in messages and origins.
void apply_toml_text(Config& config, std::string_view text, const std::string& source_name,
                     Origin::Kind kind = Origin::Kind::kFile);
void apply_override(Config& config, std::string_view key_equals_value);

}  // namespace scooter::config
