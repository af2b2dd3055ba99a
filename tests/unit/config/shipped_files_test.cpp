// The committed docs/configuration.md and config/scooterd.toml are what the schema
// generates (so they cannot drift), and the shipped config files load cleanly.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "config/loader.hpp"
#include "config/reference.hpp"
#include "support.hpp"

namespace scooter::config {
namespace {

using testing::config_error_of;
using ::testing::HasSubstr;
using testing::TempDir;

std::filesystem::path source_dir() {
  const char* dir = std::getenv("SCOOTER_SOURCE_DIR");  // NOLINT(concurrency-mt-unsafe)
  if (dir == nullptr) throw std::runtime_error("SCOOTER_SOURCE_DIR is not set (run via ctest)");
  return dir;
}

std::string read(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + file.string());
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

TEST(ConfigShippedFiles, ReferenceDocMatchesTheSchema) {
  EXPECT_TRUE(read(source_dir() / "docs/configuration.md") == generate_markdown())
      << "docs/configuration.md is stale: " << kRegenerateHint;
}

TEST(ConfigShippedFiles, ScooterdTomlMatchesTheSchema) {
  EXPECT_TRUE(read(source_dir() / "config/scooterd.toml") == generate_toml())
      << "config/scooterd.toml is stale: " << kRegenerateHint;
}

TEST(ConfigShippedFiles, ReferenceDocHasARowForEveryKey) {
  const std::string doc = generate_markdown();
  for (const KeySpec& spec : schema()) {
    EXPECT_THAT(doc, HasSubstr("| `" + std::string(spec.key) + "` |")) << spec.key;
  }
  EXPECT_THAT(doc, HasSubstr("78"));
  EXPECT_THAT(doc, HasSubstr("trace \\| debug"));  // '|' escaped inside table cells
}

TEST(ConfigShippedFiles, ScooterdTomlSetsEveryKeyToItsDefault) {
  const auto file = source_dir() / "config/scooterd.toml";
  const Config config = load_config(ConfigSources{file, false, {}});
  EXPECT_TRUE(config.same_values(Config()));
  for (const KeySpec& spec : schema()) {
    EXPECT_EQ(config.origin(spec.key).kind, Origin::Kind::kFile) << spec.key << " missing";
  }
}

TEST(ConfigShippedFiles, MisspeltKeyInScooterdTomlNamesLineAndTheKeyMeant) {
  TempDir dir;
  std::string text = read(source_dir() / "config/scooterd.toml");
  const size_t at = text.find("\npriority = ");
  ASSERT_NE(at, std::string::npos);
  const int line = 2 + static_cast<int>(std::count(text.begin(), text.begin() + at, '\n'));
  text.replace(at, 12, "\nprio = ");
  const auto file = dir.write("scooterd.toml", text);
  const ConfigError error = config_error_of([&] { load_config(file); });
  EXPECT_EQ(std::string(error.what()), file.string() + ":" + std::to_string(line) +
                                           ": key 'rt.prio' is unknown (did you mean "
                                           "'rt.priority'?)");
}

TEST(ConfigShippedFiles, SimTomlSelectsTheSimulatedBackendsWithoutRtPrivileges) {
  const Config config = load_config(ConfigSources{source_dir() / "config/sim.toml", false, {}});
  EXPECT_EQ(config.get_string("can.uri"), "sim");
  EXPECT_EQ(config.get_string("camera.uri"), "sim");
  EXPECT_EQ(config.get_string("gpio.backend"), "mock");
  EXPECT_EQ(config.get_int("rt.priority"), 0);
  EXPECT_FALSE(config.get_bool("rt.mlockall"));
}

TEST(ConfigShippedFiles, HilTomlSelectsTheMockBusAndSharedMemoryCameras) {
  const Config config = load_config(ConfigSources{source_dir() / "config/hil.toml", false, {}});
  EXPECT_EQ(config.get_string("can.uri"), "unix:/run/scooter/can.sock");
  EXPECT_EQ(config.get_string("camera.uri"), "shm:scooter");
  EXPECT_EQ(config.get_string("gpio.backend"), "mock");
}

}  // namespace
}  // namespace scooter::config
