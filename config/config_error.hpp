// The error every configuration problem becomes: it names the file, the line and the key
// and says what was expected. The daemon exits with status 78 (EX_CONFIG) on it.
#pragma once

#include <stdexcept>
#include <string>

namespace scooter::config {

// sysexits.h EX_CONFIG: the exit status of a program refusing its configuration.
inline constexpr int kExitConfig = 78;

class ConfigError : public std::runtime_error {
 public:
  // what() is "FILE:LINE: DETAIL", or "FILE: DETAIL" when line is 0.
  ConfigError(std::string file, int line, std::string key, const std::string& detail);

  // The file (or "--set KEY=VALUE" for a command-line override).
  const std::string& file() const { return file_; }
  // 1-based; 0 when the problem has no line (missing file, --set).
  int line() const { return line_; }
  // The offending key as written; empty when the problem is not about one key.
  const std::string& key() const { return key_; }

 private:
  std::string file_;
  int line_;
  std::string key_;
};

}  // namespace scooter::config
