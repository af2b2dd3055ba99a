// Loading: every class of error names the file, the line and the key and says what was
// expected; drop-ins apply in name order; --set beats drop-ins beats the file beats defaults.
#include "config/loader.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <string>
#include <vector>

#include "support.hpp"

namespace scooter::config {
namespace {

using testing::config_error_of;
using ::testing::HasSubstr;
using testing::TempDir;

Config load_text(const TempDir& dir, std::string_view text) {
  return load_config(dir.write("scooterd.toml", text));
}

TEST(ConfigLoaderErrors, UnknownKeyNamesFileLineKeyAndTheKeyItProbablyMeant) {
  TempDir dir;
  const auto file = dir.write("scooterd.toml", "[rt]\nperiod_ms = 50\nprio = 5\n");
  const ConfigError error = config_error_of([&] { load_config(file); });
  EXPECT_EQ(error.file(), file.string());
  EXPECT_EQ(error.line(), 3);
  EXPECT_EQ(error.key(), "rt.prio");
  EXPECT_EQ(std::string(error.what()),
            file.string() + ":3: key 'rt.prio' is unknown (did you mean 'rt.priority'?)");
}

TEST(ConfigLoaderErrors, UnknownKeyWithNothingCloseHasNoSuggestion) {
  TempDir dir;
  const ConfigError error = config_error_of([&] { load_text(dir, "[rt]\nweather = 1\n"); });
  EXPECT_EQ(error.line(), 2);
  EXPECT_EQ(error.key(), "rt.weather");
  EXPECT_THAT(error.what(), HasSubstr("key 'rt.weather' is unknown"));
  EXPECT_THAT(error.what(), ::testing::Not(HasSubstr("did you mean")));
}

TEST(ConfigLoaderErrors, MisspeltSectionSuggestsTheKeyInTheRightSection) {
  TempDir dir;
  const ConfigError error =
      config_error_of([&] { load_text(dir, "# lab\n\n[stero]\nfocal_px = 420.0\n"); });
  EXPECT_EQ(error.line(), 4);
  EXPECT_EQ(error.key(), "stero.focal_px");
  EXPECT_THAT(error.what(), HasSubstr("(did you mean 'stereo.focal_px'?)"));
  const ConfigError empty_table = config_error_of([&] { load_text(dir, "[log]\n[stero]\n"); });
  EXPECT_EQ(empty_table.line(), 2);
  EXPECT_EQ(empty_table.key(), "stero");
  EXPECT_THAT(empty_table.what(), HasSubstr("table [stero] is unknown (did you mean [stereo]?)"));
}

TEST(ConfigLoaderErrors, FirstProblemInReadingOrderIsReported) {
  TempDir dir;
  // toml++ sorts keys by name; the error must still be the one on the earliest line.
  const ConfigError error = config_error_of(
      [&] { load_text(dir, "[rt]\npriority = 500\ncpu = -7\n[can]\nid_heartbeat = 5000\n"); });
  EXPECT_EQ(error.line(), 2);
  EXPECT_EQ(error.key(), "rt.priority");
}

TEST(ConfigLoaderErrors, WrongTypeSaysWhatWasExpectedAndFound) {
  TempDir dir;
  const auto file = dir.write("scooterd.toml", "[rt]\npriority = \"high\"\n");
  const ConfigError error = config_error_of([&] { load_config(file); });
  EXPECT_EQ(error.line(), 2);
  EXPECT_EQ(error.key(), "rt.priority");
  EXPECT_EQ(std::string(error.what()),
            file.string() +
                ":2: key 'rt.priority' has the wrong type: expected an integer in [0, 99], "
                "found a string");

  const ConfigError fraction = config_error_of([&] { load_text(dir, "rt.priority = 5.0\n"); });
  EXPECT_THAT(fraction.what(), HasSubstr("found a number"));
  const ConfigError array = config_error_of([&] { load_text(dir, "[camera]\nfps = [20]\n"); });
  EXPECT_EQ(array.key(), "camera.fps");
  EXPECT_THAT(array.what(), HasSubstr(":2: key 'camera.fps' has the wrong type: expected a "
                                      "number in [1, 240], found an array"));
  const ConfigError boolean = config_error_of([&] { load_text(dir, "[rt]\nmlockall = 1\n"); });
  EXPECT_THAT(boolean.what(), HasSubstr("expected a bool (true or false), found an integer"));
  const ConfigError table = config_error_of([&] { load_text(dir, "[rt.priority]\nx = 1\n"); });
  EXPECT_EQ(table.key(), "rt.priority");
  EXPECT_THAT(table.what(), HasSubstr("found a table"));
}

TEST(ConfigLoaderErrors, IntegerIsAcceptedForANumber) {
  TempDir dir;
  const Config config = load_text(dir, "[rt]\nperiod_ms = 40\n");
  EXPECT_EQ(config.get_double("rt.period_ms"), 40.0);
}

TEST(ConfigLoaderErrors, OutOfRangeNamesTheValueAndTheRange) {
  TempDir dir;
  const auto file = dir.write("scooterd.toml", "[log]\nlevel = \"info\"\n\n[rt]\npriority = 120\n");
  const ConfigError error = config_error_of([&] { load_config(file); });
  EXPECT_EQ(error.line(), 5);
  EXPECT_EQ(error.key(), "rt.priority");
  EXPECT_EQ(std::string(error.what()),
            file.string() +
                ":5: key 'rt.priority' = 120 is out of range: expected an integer "
                "in [0, 99]");
  const ConfigError id = config_error_of([&] { load_text(dir, "can.id_odometry = 0x800\n"); });
  EXPECT_THAT(id.what(), HasSubstr(":1: key 'can.id_odometry' = 0x800 is out of range: "
                                   "expected an integer in [0x000, 0x7FF]"));
  const ConfigError nan = config_error_of([&] { load_text(dir, "stereo.baseline_m = nan\n"); });
  EXPECT_THAT(nan.what(), HasSubstr("key 'stereo.baseline_m' = nan is out of range"));
}

TEST(ConfigLoaderErrors, ValueNotInTheAllowedListNamesTheChoices) {
  TempDir dir;
  const auto file = dir.write("scooterd.toml", "[log]\nlevel = \"verbose\"\n");
  const ConfigError error = config_error_of([&] { load_config(file); });
  EXPECT_EQ(error.line(), 2);
  EXPECT_EQ(error.key(), "log.level");
  EXPECT_EQ(std::string(error.what()),
            file.string() +
                ":2: key 'log.level' = \"verbose\" is not allowed: expected one of "
                "trace, debug, info, warn, error, critical, off");
  const ConfigError uri = config_error_of([&] { load_text(dir, "[can]\nuri = \"can0\"\n"); });
  EXPECT_THAT(uri.what(), HasSubstr("expected one of socketcan:IF, unix:PATH, sim, replay:DIR"));
  const ConfigError gpio =
      config_error_of([&] { load_text(dir, "[gpio]\nbackend = \"mock\"\nestop = \"17\"\n"); });
  EXPECT_EQ(gpio.line(), 3);
  EXPECT_EQ(gpio.key(), "gpio.estop");
  EXPECT_THAT(gpio.what(), HasSubstr(R"(expected "CHIP:OFFSET" (e.g. "gpiochip0:17") or "none")"));
}

TEST(ConfigLoaderErrors, SyntaxErrorGivesThePositionAndTheKeyOnThatLine) {
  TempDir dir;
  const auto file = dir.write("scooterd.toml", "[log]\nlevel = \"info\"\n[rt]\npriority = = 5\n");
  const ConfigError error = config_error_of([&] { load_config(file); });
  EXPECT_EQ(error.file(), file.string());
  EXPECT_EQ(error.line(), 4);
  EXPECT_EQ(error.key(), "rt.priority");
  EXPECT_THAT(error.what(), HasSubstr(file.string() + ":4: TOML syntax error at column "));
  const ConfigError duplicate =
      config_error_of([&] { load_text(dir, "[rt]\ncpu = 1\ncpu = 2\n"); });
  EXPECT_EQ(duplicate.line(), 3);
  EXPECT_EQ(duplicate.key(), "rt.cpu");
  EXPECT_THAT(duplicate.what(), HasSubstr("TOML syntax error"));
}

TEST(ConfigLoaderErrors, MissingOrUnreadableFileIsNamed) {
  TempDir dir;
  const auto missing = dir.path() / "nope.toml";
  const ConfigError error = config_error_of([&] { load_config(missing); });
  EXPECT_EQ(error.file(), missing.string());
  EXPECT_EQ(error.line(), 0);
  EXPECT_EQ(std::string(error.what()), missing.string() +
                                           ": cannot read: No such file or directory (expected "
                                           "a readable TOML file)");
  const ConfigError directory = config_error_of([&] { load_config(dir.path()); });
  EXPECT_THAT(directory.what(), HasSubstr("is a directory"));
  if (geteuid() != 0) {  // root reads any file regardless of its mode
    const auto locked = dir.write("locked.toml", "[rt]\n");
    ASSERT_EQ(chmod(locked.c_str(), 0), 0);
    const ConfigError denied = config_error_of([&] { load_config(locked); });
    EXPECT_THAT(denied.what(), HasSubstr(locked.string() + ": cannot read: Permission denied"));
  }
}

TEST(ConfigLoaderErrors, ProblemInADropInNamesTheDropIn) {
  TempDir dir;
  const auto file = dir.write("scooterd.toml", "[rt]\npriority = 10\n");
  const auto drop_in = dir.write("scooterd.toml.d/50-lab.toml", "[camera]\n\nwidht_px = 320\n");
  const ConfigError error = config_error_of([&] { load_config(file); });
  EXPECT_EQ(error.file(), drop_in.string());
  EXPECT_EQ(error.line(), 3);
  EXPECT_EQ(error.key(), "camera.widht_px");
  EXPECT_THAT(error.what(), HasSubstr("(did you mean 'camera.width_px'?)"));
  dir.write("scooterd.toml.d/50-lab.toml", "[camera]\n");
  dir.write("scooterd.toml.d/60-bad.toml", "[camera\n");
  EXPECT_THAT(config_error_of([&] { load_config(file); }).what(),
              HasSubstr("60-bad.toml:1: TOML syntax error"));
}

TEST(ConfigLoaderErrors, MalformedOrInvalidSetIsNamedWithTheArgument) {
  const ConfigError no_equals = config_error_of([] {
    load_config(ConfigSources{{}, true, {"rt.priority"}});
  });
  EXPECT_EQ(no_equals.file(), "--set rt.priority");
  EXPECT_EQ(no_equals.key(), "rt.priority");
  EXPECT_EQ(std::string(no_equals.what()),
            "--set rt.priority: malformed override: expected KEY=VALUE (e.g. --set "
            "rt.priority=0)");
  const ConfigError empty_key = config_error_of([] {
    load_config(ConfigSources{{}, true, {"=3"}});
  });
  EXPECT_THAT(empty_key.what(), HasSubstr("the key before '=' is empty"));
  const ConfigError unknown = config_error_of([] {
    load_config(ConfigSources{{}, true, {"rt.prio=5"}});
  });
  EXPECT_EQ(unknown.key(), "rt.prio");
  EXPECT_EQ(std::string(unknown.what()),
            "--set rt.prio=5: key 'rt.prio' is unknown (did you mean 'rt.priority'?)");
  const ConfigError type = config_error_of([] {
    load_config(ConfigSources{{}, true, {"rt.priority=high"}});
  });
  EXPECT_EQ(std::string(type.what()),
            "--set rt.priority=high: key 'rt.priority' = 'high' has the wrong type: expected an "
            "integer in [0, 99]");
  const ConfigError range = config_error_of([] {
    load_config(ConfigSources{{}, true, {"camera.buffers=1"}});
  });
  EXPECT_EQ(range.key(), "camera.buffers");
  EXPECT_THAT(range.what(), HasSubstr("--set camera.buffers=1: key 'camera.buffers' = 1 is out "
                                      "of range: expected an integer in [2, 32]"));
}

TEST(ConfigLoaderErrors, RelationsBetweenKeysBlameTheValueThatWasSet) {
  TempDir dir;
  const auto file = dir.write("scooterd.toml", "[head]\npan_min_deg = 95.0\n");
  const ConfigError order = config_error_of([&] { load_config(file); });
  EXPECT_EQ(order.file(), file.string());
  EXPECT_EQ(order.line(), 2);
  EXPECT_EQ(order.key(), "head.pan_min_deg");
  EXPECT_THAT(order.what(), HasSubstr("key 'head.pan_min_deg' = 95.0 must be less than "
                                      "'head.pan_max_deg' = 90.0"));
  const ConfigError ids = config_error_of([] {
    load_config(ConfigSources{{}, true, {"can.id_heartbeat=0x110"}});
  });
  EXPECT_EQ(ids.key(), "can.id_heartbeat");
  EXPECT_THAT(ids.what(), HasSubstr("--set can.id_heartbeat=0x110: keys 'can.id_odometry' and "
                                    "'can.id_heartbeat' are both 0x110"));
  TempDir other;
  const auto gpio = other.write(
      "scooterd.toml", "[gpio]\ncamera_trigger = \"none\"\nstatus_led = \"gpiochip0:17\"\n");
  const ConfigError lines = config_error_of([&] { load_config(gpio); });
  EXPECT_EQ(lines.line(), 3);
  EXPECT_EQ(lines.key(), "gpio.status_led");
  EXPECT_THAT(lines.what(), HasSubstr("keys 'gpio.estop' and 'gpio.status_led' are both "
                                      "\"gpiochip0:17\" (default and " +
                                      gpio.string() + ":3)"));
  // "none" may stand for several unused lines.
  EXPECT_NO_THROW(
      load_config(ConfigSources{{}, true, {"gpio.estop=none", "gpio.status_led=none"}}));
}

TEST(ConfigLoader, DefaultsFillEveryKeyTheFileLeavesOut) {
  TempDir dir;
  const auto file = dir.write("scooterd.toml", "[rt]\npriority = 10\n");
  const Config config = load_config(file);
  EXPECT_EQ(config.get_int("rt.priority"), 10);
  EXPECT_EQ(config.origin("rt.priority").kind, Origin::Kind::kFile);
  EXPECT_EQ(config.origin("rt.priority").describe(), file.string() + ":2");
  EXPECT_EQ(config.get_int("camera.width_px"), 640);
  EXPECT_EQ(config.get_string("can.uri"), "socketcan:can0");
  EXPECT_EQ(config.origin("camera.width_px").kind, Origin::Kind::kDefault);
  EXPECT_EQ(config.origin("camera.width_px").describe(), "default");
  // No file at all: defaults and overrides only.
  const Config bare = load_config(ConfigSources{{}, true, {"can.uri=sim"}});
  EXPECT_EQ(bare.get_string("can.uri"), "sim");
  EXPECT_EQ(bare.get_double("rt.period_ms"), 50.0);
}

TEST(ConfigLoader, DropInsApplyInNameOrderAfterTheFile) {
  TempDir dir;
  const auto file = dir.write("scooterd.toml", "[rt]\npriority = 10\ncpu = 1\n");
  dir.write("scooterd.toml.d/20-second.toml", "[rt]\npriority = 20\n");
  dir.write("scooterd.toml.d/10-first.toml", "[rt]\npriority = 15\ncpu = 3\n");
  dir.write("scooterd.toml.d/.30-hidden.toml", "this is not toml\n");
  dir.write("scooterd.toml.d/README", "not toml either\n");
  dir.write("scooterd.toml.d/40-old.toml.bak", "[rt]\npriority = 40\n");
  const auto names = drop_in_files(file);
  ASSERT_EQ(names.size(), 2U);
  EXPECT_EQ(names[0].filename(), "10-first.toml");
  EXPECT_EQ(names[1].filename(), "20-second.toml");

  const Config config = load_config(file);
  EXPECT_EQ(config.get_int("rt.priority"), 20);
  EXPECT_EQ(config.get_int("rt.cpu"), 3);
  EXPECT_EQ(config.origin("rt.priority").kind, Origin::Kind::kDropIn);
  EXPECT_EQ(config.origin("rt.priority").file,
            (dir.path() / "scooterd.toml.d/20-second.toml").string());
  EXPECT_EQ(config.origin("rt.priority").line, 2);
  EXPECT_EQ(config.origin("rt.cpu").describe(),
            "drop-in " + (dir.path() / "scooterd.toml.d/10-first.toml").string() + ":3");

  const Config without = load_config(ConfigSources{file, false, {}});
  EXPECT_EQ(without.get_int("rt.priority"), 10);
}

TEST(ConfigLoader, SetBeatsDropInsWhichBeatTheFile) {
  TempDir dir;
  const auto file = dir.write("scooterd.toml", "[rt]\npriority = 10\n[can]\nuri = \"sim\"\n");
  dir.write("scooterd.toml.d/10-site.toml", "[rt]\npriority = 20\n");
  const Config config =
      load_config(file, {"rt.priority=30", "can.uri=unix:/tmp/a=b.sock", "rt.priority = 31"});
  EXPECT_EQ(config.get_int("rt.priority"), 31);  // the last --set wins
  EXPECT_EQ(config.origin("rt.priority").kind, Origin::Kind::kSet);
  EXPECT_EQ(config.origin("rt.priority").describe(), "--set rt.priority = 31");
  EXPECT_EQ(config.get_string("can.uri"), "unix:/tmp/a=b.sock");  // split at the first '='
  EXPECT_EQ(load_config(file).get_int("rt.priority"), 20);
}

TEST(ConfigLoader, SetReadsValuesByTheKeysType) {
  const Config config = load_config(ConfigSources{
      {},
      true,
      {"can.id_heartbeat=0x701", "rt.mlockall=false", "rt.period_ms=12.5", "rt.cpu=-1",
       "camera.right_device=", "camera.left_device=\"/dev/v4l/by-path/pci-0:1.0-video-index0\""}});
  EXPECT_EQ(config.get_int("can.id_heartbeat"), 0x701);
  EXPECT_FALSE(config.get_bool("rt.mlockall"));
  EXPECT_EQ(config.get_double("rt.period_ms"), 12.5);
  EXPECT_EQ(config.get_int("rt.cpu"), -1);
  EXPECT_EQ(config.get_string("camera.right_device"), "");
  EXPECT_EQ(config.get_string("camera.left_device"), "/dev/v4l/by-path/pci-0:1.0-video-index0");
}

TEST(ConfigLoader, DottedKeysAndTablesAreTheSame) {
  TempDir dir;
  const Config dotted = load_text(dir, "rt.priority = 7\nstereo.baseline_m = 0.1\n");
  const Config tables = load_text(dir, "[rt]\npriority = 7\n[stereo]\nbaseline_m = 0.1\n");
  EXPECT_TRUE(dotted.same_values(tables));
  EXPECT_EQ(dotted.get_int("rt.priority"), 7);
}

}  // namespace
}  // namespace scooter::config
