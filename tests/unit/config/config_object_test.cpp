// The Config object: typed getters, the hash of the effective values, --print-config
// output that loads back to the same config, and the SIGHUP reload diff.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <stdexcept>

#include "config/loader.hpp"
#include "support.hpp"

namespace scooter::config {
namespace {

using testing::config_error_of;
using ::testing::HasSubstr;
using testing::TempDir;

const Origin kTest{Origin::Kind::kSet, "test", 0};

TEST(ConfigObject, GettersAreTypedAndRejectKeysNotInTheSchema) {
  const Config config;
  EXPECT_EQ(config.get_double("rt.period_ms"), 50.0);
  EXPECT_EQ(config.get_int("rt.priority"), 80);
  EXPECT_TRUE(config.get_bool("rt.mlockall"));
  EXPECT_EQ(config.get_string("log.level"), "info");
  EXPECT_THROW((void)config.get_int("rt.period_ms"), std::logic_error);
  EXPECT_THROW((void)config.get_double("rt.priority"), std::logic_error);
  EXPECT_THROW((void)config.get_bool("rt.prio"), std::logic_error);
  EXPECT_THROW((void)config.origin("nope.nope"), std::logic_error);
  try {
    (void)config.get_string("rt.priority");
    FAIL() << "no logic_error";
  } catch (const std::logic_error& error) {
    EXPECT_THAT(error.what(), HasSubstr("'rt.priority' is int, asked for as string"));
  }
}

TEST(ConfigObject, DefaultsSatisfyTheRelationsBetweenKeys) {
  EXPECT_NO_THROW(Config().validate());
}

TEST(ConfigObject, SetValidatesLikeTheLoader) {
  Config config;
  config.set("rt.period_ms", int64_t{25}, kTest);
  EXPECT_EQ(config.get_double("rt.period_ms"), 25.0);
  EXPECT_THAT(config_error_of([&] { config.set("rt.priority", std::string("x"), kTest); }).what(),
              HasSubstr("expected an integer in [0, 99], found a string"));
  EXPECT_THAT(config_error_of([&] { config.set("rt.priority", int64_t{-1}, kTest); }).what(),
              HasSubstr("is out of range"));
  EXPECT_EQ(config_error_of([&] { config.set("rt.prio", int64_t{1}, kTest); }).key(), "rt.prio");
  EXPECT_EQ(config.get_int("rt.priority"), 80);  // a refused value leaves the old one
}

TEST(ConfigObject, HashIsStableAcrossOriginsAndChangesWithAnyValue) {
  TempDir dir;
  const Config defaults;
  const std::string hex = defaults.hash_hex();
  ASSERT_EQ(hex.size(), 16U);
  EXPECT_EQ(hex.find_first_not_of("0123456789abcdef"), std::string::npos) << hex;
  EXPECT_EQ(Config().hash(), defaults.hash());
  // Default values written into a file (with different origins) hash the same.
  const Config from_file = load_config(dir.write("a.toml", "[rt]\npriority = 80\n"));
  EXPECT_EQ(from_file.hash(), defaults.hash());
  for (const char* change : {"rt.priority=79", "log.level=debug", "rt.period_ms=50.000001",
                             "camera.right_device=", "rt.mlockall=false"}) {
    Config changed;
    apply_override(changed, change);
    EXPECT_NE(changed.hash(), defaults.hash()) << change;
    EXPECT_NE(changed.hash_hex(), hex) << change;
  }
  EXPECT_THAT(defaults.canonical_text(), HasSubstr("can.id_odometry = 0x110\n"));
  EXPECT_THAT(defaults.canonical_text(), HasSubstr("rt.period_ms = 50.0\n"));
}

TEST(ConfigObject, PrintedConfigSaysWhereEachValueCameFromAndLoadsBack) {
  TempDir dir;
  const auto file = dir.write("scooterd.toml", "[camera]\nformat = \"YUYV\"\n");
  dir.write("scooterd.toml.d/10-x.toml", "[stereo]\nbaseline_m = 0.15\n");
  const Config config = load_config(file, {"rt.priority=3", "camera.left_device=/dev/a \"q\""});
  const std::string text = config.to_toml();
  EXPECT_THAT(text, HasSubstr("hash " + config.hash_hex()));
  EXPECT_THAT(text, HasSubstr("format = \"YUYV\"  # " + file.string() + ":2\n"));
  EXPECT_THAT(text, HasSubstr("baseline_m = 0.15  # drop-in "));
  EXPECT_THAT(text, HasSubstr("priority = 3  # --set rt.priority=3\n"));
  EXPECT_THAT(text, HasSubstr("width_px = 640  # default\n"));
  EXPECT_THAT(text, HasSubstr("id_heartbeat = 0x700  # default\n"));

  const Config again = load_config(dir.write("printed.toml", text));
  EXPECT_TRUE(again.same_values(config));
  EXPECT_EQ(again.hash(), config.hash());
  EXPECT_EQ(again.get_string("camera.left_device"), "/dev/a \"q\"");
}

TEST(ConfigObject, ReloadDiffSplitsReloadableFromRestartKeys) {
  const Config running;
  Config same;
  EXPECT_TRUE(diff(running, same).empty());
  EXPECT_TRUE(diff(running, same).reloadable());
  EXPECT_EQ(diff(running, same).describe(), "no changes");

  Config reloadable;
  apply_override(reloadable, "log.level=debug");
  apply_override(reloadable, "safety.odometry_stale_ms=80");
  const ConfigDiff soft = diff(running, reloadable);
  ASSERT_EQ(soft.changes.size(), 2U);
  EXPECT_TRUE(soft.reloadable());
  EXPECT_TRUE(soft.restart_keys().empty());
  EXPECT_EQ(soft.reloadable_keys(),
            (std::vector<std::string_view>{"log.level", "safety.odometry_stale_ms"}));
  EXPECT_EQ(soft.changes[0].before, "\"info\"");
  EXPECT_EQ(soft.changes[0].after, "\"debug\"");

  Config hard = reloadable;
  apply_override(hard, "rt.priority=10");
  const ConfigDiff refused = diff(running, hard);
  EXPECT_FALSE(refused.reloadable());
  EXPECT_EQ(refused.restart_keys(), (std::vector<std::string_view>{"rt.priority"}));
  EXPECT_EQ(refused.reloadable_keys().size(), 2U);
  EXPECT_THAT(refused.describe(), HasSubstr("rt.priority 80 -> 10 (needs restart)"));
  EXPECT_THAT(refused.describe(), HasSubstr("log.level \"info\" -> \"debug\""));
}

TEST(ConfigReload, AcceptsAFileThatChangesOnlyReloadableKeys) {
  TempDir dir;
  const auto file = dir.write("scooterd.toml", "[log]\nlevel = \"info\"\n");
  const Config running = load_config(file);
  dir.write("scooterd.toml", "[log]\nlevel = \"debug\"\n[robot]\nmax_speed_m_s = 0.5\n");
  const ReloadDecision decision = decide_reload(running, ConfigSources{file, true, {}});
  EXPECT_TRUE(decision.accepted) << decision.reason;
  EXPECT_EQ(decision.config.get_string("log.level"), "debug");
  EXPECT_EQ(decision.config.get_double("robot.max_speed_m_s"), 0.5);
  EXPECT_EQ(decision.diff.changes.size(), 2U);
  EXPECT_THAT(decision.reason, HasSubstr("configuration reloaded: log.level"));
}

TEST(ConfigReload, RefusesARestartKeyChangeAndKeepsTheRunningConfig) {
  TempDir dir;
  const auto file = dir.write("scooterd.toml", "[rt]\npriority = 80\n");
  const Config running = load_config(file);
  dir.write("scooterd.toml", "[rt]\npriority = 10\n[log]\nlevel = \"debug\"\n");
  const ReloadDecision decision = decide_reload(running, ConfigSources{file, true, {}});
  EXPECT_FALSE(decision.accepted);
  EXPECT_EQ(decision.config.get_int("rt.priority"), 80);
  EXPECT_EQ(decision.config.get_string("log.level"), "info");  // all or nothing
  EXPECT_EQ(decision.config.hash(), running.hash());
  EXPECT_THAT(decision.reason, HasSubstr("it changes rt.priority, which need a restart"));
}

TEST(ConfigReload, RefusesAFileThatDoesNotValidateSayingWhere) {
  TempDir dir;
  const auto file = dir.write("scooterd.toml", "[log]\nlevel = \"info\"\n");
  const Config running = load_config(file);
  dir.write("scooterd.toml", "[log]\nlevel = \"loud\"\n");
  const ReloadDecision decision = decide_reload(running, ConfigSources{file, true, {}});
  EXPECT_FALSE(decision.accepted);
  EXPECT_TRUE(decision.diff.empty());
  EXPECT_EQ(decision.config.get_string("log.level"), "info");
  EXPECT_THAT(decision.reason, HasSubstr(file.string() + ":2: key 'log.level' = \"loud\""));
}

}  // namespace
}  // namespace scooter::config
