// scooter-config-doc: prints docs/configuration.md, or with --toml the complete
// commented config/scooterd.toml, both generated from the configuration schema.
#include <cstdio>
#include <string_view>

#include "config/reference.hpp"

namespace {

constexpr const char* kUsage =
    "usage: scooter-config-doc [--toml]\n"
    "Prints the configuration reference (docs/configuration.md) generated from the schema;\n"
    "with --toml, the complete commented config/scooterd.toml instead.\n";

}  // namespace

int main(int argc, char** argv) {
  bool toml = false;
  for (int i = 1; i < argc; ++i) {
    const std::string_view arg = argv[i];
    if (arg == "--toml") {
      toml = true;
    } else if (arg == "--help" || arg == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    } else {
      std::fprintf(stderr, "scooter-config-doc: unknown argument '%s'\n%s", argv[i], kUsage);
      return 2;
    }
  }
  const std::string text =
      toml ? scooter::config::generate_toml() : scooter::config::generate_markdown();
  if (std::fwrite(text.data(), 1, text.size(), stdout) != text.size() || std::fflush(stdout) != 0) {
    std::perror("scooter-config-doc: writing stdout");
    return 1;
  }
  return 0;
}
