// The schema table is consistent (names, units, defaults inside their ranges), holds the
// keys other layers rely on, and its helpers (suggestions, GPIO lines, value text) work.
#include "config/schema.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <set>
#include <string>

#include "config/value.hpp"

namespace scooter::config {
namespace {

bool ends_with(std::string_view text, std::string_view suffix) {
  return text.size() >= suffix.size() && text.substr(text.size() - suffix.size()) == suffix;
}

TEST(ConfigSchema, EveryKeyIsWellFormedWithItsDefaultInRange) {
  std::set<std::string_view> section_names;
  for (const SectionSpec& section : sections()) {
    EXPECT_TRUE(section_names.insert(section.name).second) << section.name;
    EXPECT_FALSE(section.description.empty()) << section.name;
  }
  std::set<std::string_view> keys;
  for (const KeySpec& spec : schema()) {
    SCOPED_TRACE(std::string(spec.key));
    EXPECT_TRUE(keys.insert(spec.key).second) << "defined twice";
    EXPECT_EQ(std::count(spec.key.begin(), spec.key.end(), '.'), 1) << "expected section.name";
    EXPECT_TRUE(std::all_of(spec.key.begin(), spec.key.end(), [](char c) {
      return std::islower(static_cast<unsigned char>(c)) != 0 ||
             std::isdigit(static_cast<unsigned char>(c)) != 0 || c == '_' || c == '.';
    })) << "expected snake_case";
    EXPECT_TRUE(section_names.count(spec.section())) << "section without a description";
    EXPECT_FALSE(spec.description.empty());
    EXPECT_TRUE(in_range(spec, default_value(spec))) << "default outside its own range";
    if (spec.type == ValueType::kInt) {
      EXPECT_LE(spec.int_min, spec.int_max);
    }
    if (spec.type == ValueType::kDouble) {
      EXPECT_LT(spec.double_min, spec.double_max);
    }
  }
}

TEST(ConfigSchema, KeysSayTheirNonSiUnitInTheName) {
  const std::pair<std::string_view, std::string_view> kSuffixUnit[] = {
      {"_ms", "ms"},  {"_deg", "deg"}, {"_px", "px"},       {"_hz", "Hz"},
      {"_kb", "KiB"}, {"_m", "m"},     {"_deg_s", "deg/s"}, {"_m_s", "m/s"}};
  for (const KeySpec& spec : schema()) {
    for (const auto& [suffix, unit] : kSuffixUnit) {
      if (ends_with(spec.key, suffix)) {
        EXPECT_EQ(spec.unit, unit) << spec.key;
      }
    }
  }
}

TEST(ConfigSchema, HoldsTheKeysTheOtherLayersReadWithTheDesignDefaults) {
  ASSERT_NE(find_key("rt.period_ms"), nullptr);
  EXPECT_EQ(find_key("rt.period_ms")->double_default, 50.0);
  EXPECT_EQ(find_key("stages.sense_ms")->double_default, 1.0);
  EXPECT_EQ(find_key("stages.predict_ms")->double_default, 0.2);
  EXPECT_EQ(find_key("stages.stereo_ms")->double_default, 15.0);
  EXPECT_EQ(find_key("stages.localize_ms")->double_default, 5.0);
  EXPECT_EQ(find_key("stages.map_ms")->double_default, 5.0);
  EXPECT_EQ(find_key("stages.gaze_ms")->double_default, 3.0);
  EXPECT_EQ(find_key("stages.control_ms")->double_default, 0.5);
  EXPECT_EQ(find_key("stages.actuate_ms")->double_default, 1.0);
  EXPECT_EQ(find_key("can.id_odometry")->int_default, 0x110);
  EXPECT_EQ(find_key("can.id_head_state")->int_default, 0x111);
  EXPECT_EQ(find_key("can.id_drive_command")->int_default, 0x210);
  EXPECT_EQ(find_key("can.id_head_command")->int_default, 0x211);
  EXPECT_EQ(find_key("can.id_heartbeat")->int_default, 0x700);
  EXPECT_EQ(find_key("can.id_heartbeat")->int_max, 0x7FF);
  EXPECT_EQ(find_key("camera.width_px")->int_default, 640);
  EXPECT_EQ(find_key("camera.height_px")->int_default, 480);
  EXPECT_EQ(find_key("safety.odometry_stale_ms")->double_default, 50.0);
  EXPECT_EQ(find_key("log.level")->reload, Reload::kSighup);
  EXPECT_EQ(find_key("rt.priority")->reload, Reload::kRestart);
  EXPECT_EQ(find_key("control.socket")->string_default, "/run/scooterd/control.sock");
  EXPECT_EQ(find_key("paths.state_dir")->string_default, "/var/lib/scooterd");
  EXPECT_EQ(find_key("rt.prio"), nullptr);
}

TEST(ConfigSchema, SuggestsTheKeyAMisspeltOneMeant) {
  EXPECT_EQ(suggest_key("rt.prio"), "rt.priority");              // abbreviation
  EXPECT_EQ(suggest_key("rt.priorty"), "rt.priority");           // dropped letter
  EXPECT_EQ(suggest_key("camera.widht_px"), "camera.width_px");  // transposition
  EXPECT_EQ(suggest_key("stereo.baseline"), "stereo.baseline_m");
  EXPECT_EQ(suggest_key("camera.baseline_m"), "stereo.baseline_m");  // wrong section
  EXPECT_EQ(suggest_key("RT.Priority"), "rt.priority");
  EXPECT_EQ(suggest_key("camera.fmt"), "camera.format");  // abbreviation beats two edits
  EXPECT_EQ(suggest_key("stage.gaze_ms"), "stages.gaze_ms");
  EXPECT_EQ(suggest_key("level"), "log.level");
  EXPECT_EQ(suggest_key("stero.focal_px"), "stereo.focal_px");
  EXPECT_EQ(suggest_key("weather.forecast"), "");
  EXPECT_EQ(suggest_section("stero"), "stereo");
  EXPECT_EQ(suggest_section("weather"), "");
}

TEST(ConfigSchema, StringFormsAcceptSchemesWithTextAndRejectTheRest) {
  const KeySpec& can = *find_key("can.uri");
  EXPECT_TRUE(string_acceptable(can, "socketcan:can0"));
  EXPECT_TRUE(string_acceptable(can, "unix:/run/scooter/can.sock"));
  EXPECT_TRUE(string_acceptable(can, "sim"));
  EXPECT_TRUE(string_acceptable(can, "replay:/tmp/run1"));
  EXPECT_FALSE(string_acceptable(can, "socketcan:"));
  EXPECT_FALSE(string_acceptable(can, "tcp:host"));
  EXPECT_FALSE(string_acceptable(can, "simulation"));
  EXPECT_EQ(expectation(can), "one of socketcan:IF, unix:PATH, sim, replay:DIR");
  const KeySpec& format = *find_key("camera.format");
  EXPECT_TRUE(string_acceptable(format, "YUYV"));
  EXPECT_FALSE(string_acceptable(format, "yuyv"));
  EXPECT_TRUE(string_acceptable(*find_key("camera.right_device"), ""));
}

TEST(ConfigSchema, GpioLinesAreChipColonOffsetOrNone) {
  const auto line = parse_gpio_line("gpiochip0:17");
  ASSERT_TRUE(line.has_value());
  EXPECT_EQ(line->chip, "gpiochip0");
  EXPECT_EQ(line->offset, 17U);
  EXPECT_EQ(parse_gpio_line("/dev/gpiochip1:3")->chip, "/dev/gpiochip1");
  EXPECT_FALSE(parse_gpio_line("none").has_value());
  for (const char* bad : {"gpiochip0", ":17", "gpiochip0:", "gpiochip0:x", "gpiochip0:-1",
                          "gpiochip0:70000", "gpio chip:1", "a:b:1", "", "None"}) {
    EXPECT_FALSE(is_gpio_line(bad)) << bad;
    EXPECT_THROW((void)parse_gpio_line(bad), std::invalid_argument) << bad;
  }
}

TEST(ConfigValue, FormatsCanonicallyAndParsesSetTextByType) {
  EXPECT_EQ(format_double(50.0), "50.0");
  EXPECT_EQ(format_double(0.2), "0.2");
  EXPECT_EQ(format_double(-1e-7), "-1e-07");
  EXPECT_EQ(format_double(100000.0), "100000.0");
  EXPECT_EQ(format_double(-0.0), "-0.0");
  EXPECT_EQ(format_number(100000.0), "100000");
  EXPECT_EQ(format_number(0.25), "0.25");
  EXPECT_EQ(format_int(0x110, true), "0x110");
  EXPECT_EQ(format_int(0x7, true), "0x007");
  EXPECT_EQ(format_int(-1, false), "-1");
  EXPECT_EQ(quote_toml("a\"b\\c\n"), R"("a\"b\\c\n")");

  const KeySpec& id = *find_key("can.id_heartbeat");
  EXPECT_EQ(parse_value_text(id, "0x701"), Value(int64_t{0x701}));
  EXPECT_EQ(parse_value_text(id, "1793"), Value(int64_t{1793}));
  EXPECT_EQ(parse_value_text(*find_key("rt.cpu"), "-1"), Value(int64_t{-1}));
  EXPECT_FALSE(parse_value_text(id, "0x").has_value());
  EXPECT_FALSE(parse_value_text(id, "12abc").has_value());
  EXPECT_FALSE(parse_value_text(id, "99999999999999999999").has_value());
  const KeySpec& period = *find_key("rt.period_ms");
  EXPECT_EQ(parse_value_text(period, "12.5"), Value(12.5));
  EXPECT_FALSE(parse_value_text(period, "fast").has_value());
  const KeySpec& mlock = *find_key("rt.mlockall");
  EXPECT_EQ(parse_value_text(mlock, "false"), Value(false));
  EXPECT_EQ(parse_value_text(mlock, "1"), Value(true));
  EXPECT_FALSE(parse_value_text(mlock, "yes").has_value());
  const KeySpec& uri = *find_key("can.uri");
  EXPECT_EQ(parse_value_text(uri, "sim"), Value(std::string("sim")));
  EXPECT_EQ(parse_value_text(uri, "\"sim\""), Value(std::string("sim")));
}

TEST(ConfigValue, RangeExcludesNanAndTheWrongAlternative) {
  const KeySpec& period = *find_key("rt.period_ms");
  EXPECT_TRUE(in_range(period, Value(20.0)));
  EXPECT_FALSE(in_range(period, Value(std::nan(""))));
  EXPECT_FALSE(in_range(period, Value(0.0)));
  EXPECT_FALSE(in_range(period, Value(int64_t{20})));
  EXPECT_EQ(range_text(period), "[0.1, 1000]");
  EXPECT_EQ(range_text(*find_key("can.id_odometry")), "[0x000, 0x7FF]");
}

}  // namespace
}  // namespace scooter::config
