// Fuzz target: the config loader (DESIGN.md section 8). Any TOML text becomes a valid Config
// or a ConfigError naming the source, never another exception or a crash; a Config that
// loads is printed with to_toml() and loaded again to the same values and hash.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>

#include "config/config.hpp"
#include "config/config_error.hpp"
#include "config/loader.hpp"
#include "tests/fuzz/fuzz_check.hpp"

namespace {

constexpr const char* kSource = "fuzz.toml";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using scooter::config::Config;
  using scooter::config::ConfigError;
  const std::string_view text(reinterpret_cast<const char*>(data), size);

  Config config;
  try {
    scooter::config::apply_toml_text(config, text, kSource);
    config.validate();
  } catch (const ConfigError& e) {
    FUZZ_CHECK(e.file() == kSource, "a ConfigError names the file it came from");
    FUZZ_CHECK(e.line() >= 0, "a ConfigError line is 1-based or 0");
    FUZZ_CHECK(std::string_view(e.what()).starts_with(kSource), "what() starts with the file");
    scooter::fuzz::note("refused: %s", e.what());
    return 0;
  }
  // Any other exception escapes: libFuzzer reports it as a crash (std::terminate).

  const std::string printed = config.to_toml();
  Config again;
  try {
    scooter::config::apply_toml_text(again, printed, "printed.toml");
    again.validate();
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "to_toml() output refused: %s\n--- printed:\n%s\n", e.what(),
                 printed.c_str());
    FUZZ_CHECK(false, "the printed config loads again");
  }
  FUZZ_CHECK(again.same_values(config), "printing and loading keeps every value");
  FUZZ_CHECK(again.hash() == config.hash(), "printing and loading keeps the hash");
  scooter::fuzz::note("loaded, hash %s", config.hash_hex().c_str());
  return 0;
}
