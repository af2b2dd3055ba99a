// Generation of docs/configuration.md and config/scooterd.toml from the schema.
#include "config/reference.hpp"

#include <string_view>

#include "config/loader.hpp"
#include "config/schema.hpp"
#include "config/value.hpp"

namespace scooter::config {
namespace {

std::string escape_cell(std::string_view text) {
  std::string out;
  for (const char c : text) {
    if (c == '|') out += '\\';
    out += c;
  }
  return out;
}

std::string reload_word(Reload reload) {
  return reload == Reload::kSighup ? "SIGHUP" : "restart";
}

const SectionSpec* find_section(std::string_view name) {
  for (const SectionSpec& section : sections()) {
    if (section.name == name) return &section;
  }
  return nullptr;
}

}  // namespace

std::string generate_markdown() {
  std::string out;
  out += "# Configuration reference\n\n";
  out += "<!-- Generated from the schema (config/schema.cpp) by scooter-config-doc; do not edit.\n";
  out += "     Regenerate: build/dev/config/scooter-config-doc > docs/configuration.md -->\n\n";
  out += "scooterd reads its configuration from three sources, each overriding the one before:\n\n";
  out += "1. the TOML file given with `--config FILE` (default `" +
         std::string(kDefaultConfigFile) + "`);\n";
  out +=
      "2. its drop-ins, `FILE.d/*.toml`, in name order (e.g. `10-site.toml` before "
      "`20-lab.toml`);\n";
  out += "   hidden files and files not ending in `.toml` are ignored;\n";
  out +=
      "3. `--set KEY=VALUE` on the command line, in the order given. The value is read as "
      "the key's\n";
  out +=
      "   type: `true`/`false`, decimal or `0x` hex integers, numbers, strings without "
      "quotes.\n\n";
  out +=
      "Keys are `section.name`: in a file, `name = value` under a `[section]` table (or "
      "the dotted\n";
  out +=
      "`section.name = value`). An integer may be given for a number. Units are SI unless "
      "the key's\n";
  out +=
      "name says otherwise (`_ms`, `_deg`, `_px`, `_hz`, `_kb`). A key that is absent has "
      "its default.\n\n";
  out +=
      "Every problem stops start-up with a message naming the file, the line and the key, "
      "and what\n";
  out +=
      "was expected: an unknown key (with the key it probably meant), a wrong type, a value "
      "out of\n";
  out +=
      "range or not among the allowed forms, a TOML syntax error, a missing or unreadable "
      "file, a\n";
  out += "malformed `--set`. For example:\n\n";
  out +=
      "```\n/etc/scooterd/scooterd.toml:12: key 'rt.prio' is unknown (did you mean "
      "'rt.priority'?)\n```\n\n";
  out +=
      "scooterd then exits with status 78 (`EX_CONFIG`). `scooterd --check-config FILE` "
      "validates a\n";
  out +=
      "file (with its drop-ins) and exits 0 or 78; `scooterd --print-config` prints the "
      "effective\n";
  out +=
      "configuration, each value with where it came from. The start-up log names the "
      "hash of the\n";
  out += "effective configuration (FNV-1a 64 of its canonical text).\n\n";
  out +=
      "On SIGHUP scooterd reads the same sources again. It applies the new configuration "
      "only when it\n";
  out +=
      "validates and every changed key is marked SIGHUP below; otherwise it logs why and "
      "keeps the\n";
  out += "old one. Keys marked restart take effect at the next start.\n\n";
  out +=
      "Shipped files: `config/scooterd.toml` (the real scooter: every key at its default, "
      "commented),\n";
  out +=
      "`config/sim.toml` (the in-process simulator) and `config/hil.toml` (the simulator "
      "as separate\n";
  out += "processes: mock CAN bus over `unix:`, cameras over `shm:`).\n";

  out += "\nBesides each key's own range, these must hold between keys:\n\n";
  for (const KeyOrder& order : key_orders()) {
    out += "- `" + std::string(order.lower) + "` < `" + std::string(order.upper) + "`\n";
  }
  for (const DistinctKeys& group : distinct_keys()) {
    out += "- ";
    for (size_t i = 0; i < group.keys.size(); ++i) {
      out += (i == 0 ? "`" : ", `") + std::string(group.keys[i]) + "`";
    }
    out += " all differ";
    if (!group.unused.empty()) out += " (except `" + std::string(group.unused) + "`)";
    out += "\n";
  }

  std::string_view section;
  for (const KeySpec& spec : schema()) {
    if (spec.section() != section) {
      section = spec.section();
      out += "\n## `[" + std::string(section) + "]`\n\n";
      if (const SectionSpec* s = find_section(section)) {
        out += std::string(s->description) + "\n\n";
      }
      out += "| key | type | default | unit | range | reload | description |\n";
      out += "|---|---|---|---|---|---|---|\n";
    }
    const std::string def = format_toml(spec, default_value(spec));
    out += "| `" + std::string(spec.key) + "` | " + to_string(spec.type) + " | `" +
           escape_cell(def) + "` | " + escape_cell(spec.unit) + " | " +
           escape_cell(range_text(spec)) + " | " + reload_word(spec.reload) + " | " +
           escape_cell(spec.description) + " |\n";
  }
  return out;
}

std::string generate_toml() {
  std::string out;
  out += "# scooterd configuration for the real scooter: every key, at its default.\n";
  out +=
      "# Generated from the schema (config/schema.cpp) by scooter-config-doc --toml; do not "
      "edit.\n";
  out += "# docs/configuration.md describes every key. Put local changes in drop-ins,\n";
  out += "# scooterd.toml.d/*.toml, or give them with --set KEY=VALUE.\n";
  std::string_view section;
  for (const KeySpec& spec : schema()) {
    if (spec.section() != section) {
      section = spec.section();
      out += "\n[" + std::string(section) + "]\n";
    }
    out += "# " + std::string(spec.description) + "\n";
    std::string what = to_string(spec.type);
    if (spec.type != ValueType::kBool) what += ", " + range_text(spec);
    if (!spec.unit.empty()) what += " " + std::string(spec.unit);
    out += "# " + what + "; " +
           (spec.reload == Reload::kSighup ? "reloaded on SIGHUP" : "needs a restart") + "\n";
    out += std::string(spec.name()) + " = " + format_toml(spec, default_value(spec)) + "\n";
  }
  return out;
}

}  // namespace scooter::config
