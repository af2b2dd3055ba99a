// Loading TOML files, drop-ins and --set overrides into a Config (see loader.hpp).
#include "config/loader.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <memory>
#include <system_error>

namespace scooter::config {
namespace {

namespace fs = std::filesystem;

std::string errno_text(int error) {
  return std::error_code(error, std::generic_category()).message();
}

std::string read_whole_file(const fs::path& file) {
  std::error_code ec;
  if (fs::is_directory(file, ec)) {
    throw ConfigError(file.string(), 0, "", "cannot read: is a directory (expected a TOML file)");
  }
  const std::unique_ptr<std::FILE, int (*)(std::FILE*)> stream(std::fopen(file.c_str(), "rb"),
                                                               &std::fclose);
  if (!stream) {
    throw ConfigError(file.string(), 0, "",
                      "cannot read: " + errno_text(errno) + " (expected a readable TOML file)");
  }
  std::string text;
  char buffer[8192];
  size_t n = 0;
  while ((n = std::fread(buffer, 1, sizeof buffer, stream.get())) > 0) text.append(buffer, n);
  if (std::ferror(stream.get()) != 0) {
    throw ConfigError(file.string(), 0, "", "cannot read: " + errno_text(errno));
  }
  return text;
}

std::string_view trim(std::string_view text) {
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.front())) != 0) {
    text.remove_prefix(1);
  }
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back())) != 0) {
    text.remove_suffix(1);
  }
  return text;
}

// The key a syntax error is about, as far as the text says: the most recent [table]
// header before the line joined with the bare key the line starts with.
std::string key_at_line(std::string_view text, size_t line_number) {
  std::string table;
  size_t line_index = 1;
  while (line_index <= line_number && !text.empty()) {
    const size_t end = text.find('\n');
    const std::string_view line = trim(text.substr(0, end));
    if (line_index == line_number) {
      const size_t eq = line.find('=');
      if (eq == std::string_view::npos) return table;
      const std::string_view key = trim(line.substr(0, eq));
      const bool bare = !key.empty() && std::all_of(key.begin(), key.end(), [](char c) {
        return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '_' || c == '-' || c == '.';
      });
      if (!bare) return table;
      return table.empty() ? std::string(key) : table + "." + std::string(key);
    }
    if (line.size() > 2 && line.front() == '[' && line.back() == ']') {
      std::string_view header = trim(line.substr(1, line.size() - 2));
      if (!header.empty() && header.front() == '[') header = trim(header.substr(1));
      if (!header.empty() && header.back() == ']')
        header = trim(header.substr(0, header.size() - 1));
      table = std::string(header);
    }
    if (end == std::string_view::npos) break;
    text.remove_prefix(end + 1);
    ++line_index;
  }
  return table;
}

const char* node_kind(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::table:
      return "a table";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::date:
      return "a date";
    case toml::node_type::time:
      return "a time";
    case toml::node_type::date_time:
      return "a date-time";
    default:
      return "a value";
  }
}

struct Leaf {
  std::string key;
  const toml::node* node;
  toml::source_position position;
};

bool is_section(std::string_view name) {
  const auto all = sections();
  return std::any_of(all.begin(), all.end(), [&](const SectionSpec& s) { return s.name == name; });
}

void collect_leaves(const toml::table& table, const std::string& prefix, std::vector<Leaf>& out) {
  for (const auto& [k, node] : table) {
    std::string path = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    const toml::table* sub = node.as_table();
    // An empty table under a known section is harmless; its keys are checked one by one.
    if (sub != nullptr && find_key(path) == nullptr && (!sub->empty() || is_section(path))) {
      collect_leaves(*sub, path, out);
    } else {
      out.push_back({std::move(path), &node, k.source().begin});
    }
  }
}

}  // namespace

void apply_toml_text(Config& config, std::string_view text, const std::string& source_name,
                     Origin::Kind kind) {
  toml::table table;
  try {
    table = toml::parse(text, std::string_view(source_name));
  } catch (const toml::parse_error& error) {
    const auto& begin = error.source().begin;
    throw ConfigError(source_name, static_cast<int>(begin.line), key_at_line(text, begin.line),
                      "TOML syntax error at column " + std::to_string(begin.column) + ": " +
                          std::string(error.description()));
  }
  std::vector<Leaf> leaves;
  collect_leaves(table, "", leaves);
  // toml++ keeps keys sorted by name; report the first problem in reading order.
  std::sort(leaves.begin(), leaves.end(), [](const Leaf& a, const Leaf& b) {
    return a.position.line != b.position.line ? a.position.line < b.position.line
                                              : a.position.column < b.position.column;
  });
  for (const Leaf& leaf : leaves) {
    const Origin origin{kind, source_name, static_cast<int>(leaf.position.line)};
    const KeySpec* spec = find_key(leaf.key);
    if (spec == nullptr && leaf.node->is_table()) {
      std::string detail = "table [" + leaf.key + "] is unknown";
      const std::string_view suggestion = suggest_section(leaf.key);
      if (!suggestion.empty()) detail += " (did you mean [" + std::string(suggestion) + "]?)";
      throw ConfigError(source_name, origin.line, leaf.key, detail);
    }
    Value value;
    if (const auto* b = leaf.node->as_boolean()) {
      value = b->get();
    } else if (const auto* i = leaf.node->as_integer()) {
      value = i->get();
    } else if (const auto* d = leaf.node->as_floating_point()) {
      value = d->get();
    } else if (const auto* s = leaf.node->as_string()) {
      value = s->get();
    } else if (spec != nullptr) {
      throw ConfigError(source_name, origin.line, leaf.key,
                        "key '" + leaf.key + "' has the wrong type: expected " +
                            typed_expectation(*spec) + ", found " + node_kind(*leaf.node));
    }
    config.set(leaf.key, std::move(value), origin);  // unknown key, type, range
  }
}

void apply_toml_file(Config& config, const fs::path& file, Origin::Kind kind) {
  apply_toml_text(config, read_whole_file(file), file.string(), kind);
}

std::vector<fs::path> drop_in_files(const fs::path& file) {
  fs::path dir = file;
  dir += ".d";
  std::error_code ec;
  const fs::file_status status = fs::status(dir, ec);
  if (ec || status.type() == fs::file_type::not_found) return {};
  if (!fs::is_directory(status)) {
    throw ConfigError(dir.string(), 0, "", "is not a directory (expected drop-ins *.toml)");
  }
  std::vector<fs::path> files;
  fs::directory_iterator it(dir, ec);
  if (ec)
    throw ConfigError(dir.string(), 0, "", "cannot read the drop-in directory: " + ec.message());
  for (const fs::directory_entry& entry : it) {
    const std::string name = entry.path().filename().string();
    if (name.empty() || name.front() == '.' || entry.path().extension() != ".toml") continue;
    if (!entry.is_regular_file(ec)) continue;
    files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end(), [](const fs::path& a, const fs::path& b) {
    return a.filename().string() < b.filename().string();
  });
  return files;
}

void apply_override(Config& config, std::string_view key_equals_value) {
  const std::string argument(key_equals_value);
  const size_t eq = key_equals_value.find('=');
  if (eq == std::string_view::npos) {
    throw ConfigError("--set " + argument, 0, std::string(trim(key_equals_value)),
                      "malformed override: expected KEY=VALUE (e.g. --set rt.priority=0)");
  }
  const std::string key(trim(key_equals_value.substr(0, eq)));
  std::string_view text = key_equals_value.substr(eq + 1);
  const Origin origin{Origin::Kind::kSet, argument, 0};
  const KeySpec* spec = find_key(key);
  if (key.empty()) {
    throw ConfigError("--set " + argument, 0, key,
                      "malformed override: the key before '=' is empty (expected KEY=VALUE)");
  }
  if (spec == nullptr) {
    config.set(key, Value{}, origin);  // throws: unknown key, with a suggestion
    return;
  }
  if (spec->type != ValueType::kString) text = trim(text);
  const std::optional<Value> value = parse_value_text(*spec, text);
  if (!value) {
    throw ConfigError("--set " + argument, 0, key,
                      "key '" + key + "' = '" + std::string(text) +
                          "' has the wrong type: expected " + typed_expectation(*spec));
  }
  config.set(key, *value, origin);
}

Config load_config(const ConfigSources& sources) {
  Config config;
  if (sources.file) {
    apply_toml_file(config, *sources.file, Origin::Kind::kFile);
    if (sources.drop_ins) {
      for (const fs::path& drop_in : drop_in_files(*sources.file)) {
        apply_toml_file(config, drop_in, Origin::Kind::kDropIn);
      }
    }
  }
  for (const std::string& override_text : sources.overrides) apply_override(config, override_text);
  config.validate();
  return config;
}

ReloadDecision decide_reload(const Config& running, const ConfigSources& sources) {
  ReloadDecision decision;
  decision.config = running;
  Config loaded;
  try {
    loaded = load_config(sources);
  } catch (const ConfigError& error) {
    decision.reason =
        std::string("new configuration refused, keeping the running one: ") + error.what();
    return decision;
  }
  decision.diff = diff(running, loaded);
  if (!decision.diff.reloadable()) {
    std::string keys;
    for (const std::string_view key : decision.diff.restart_keys()) {
      keys += (keys.empty() ? "" : ", ") + std::string(key);
    }
    decision.reason = "new configuration refused, keeping the running one: it changes " + keys +
                      ", which need a restart (" + decision.diff.describe() + ")";
    return decision;
  }
  decision.accepted = true;
  decision.config = std::move(loaded);
  decision.reason = decision.diff.empty() ? "configuration unchanged"
                                          : "configuration reloaded: " + decision.diff.describe();
  return decision;
}

Config load_config(const fs::path& file, const std::vector<std::string>& overrides) {
  return load_config(ConfigSources{file, true, overrides});
}

}  // namespace scooter::config
