// The configuration reference and the shipped config/scooterd.toml, both generated from
// the schema so they cannot drift from it (scooter-config-doc prints them; a test
// compares them with the committed copies).
#pragma once

#include <string>

namespace scooter::config {

// docs/configuration.md: an introduction (file, drop-ins, --set, reload, exit status 78)
// and one table per section.
std::string generate_markdown();

// config/scooterd.toml: every key at its default, each with a comment saying what it is,
// its unit, range and whether SIGHUP reloads it.
std::string generate_toml();

// How to regenerate both, for the test that finds them stale.
inline constexpr const char* kRegenerateHint =
    "regenerate with: build/dev/config/scooter-config-doc > docs/configuration.md && "
    "build/dev/config/scooter-config-doc --toml > config/scooterd.toml";

}  // namespace scooter::config
