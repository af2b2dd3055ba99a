// World file loader and validation (DESIGN.md section 9) with toml++.
#include "sim/world.hpp"

#include <fmt/format.h>
#include <toml++/toml.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <initializer_list>
#include <numbers>
#include <optional>
#include <sstream>

#include "sim/ground_truth.hpp"

namespace scooter::sim {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

constexpr std::array<std::string_view, 6> kTextureNames = {"noise",   "stripes", "bricks",
                                                           "checker", "plain",   "posters"};

std::string join(std::initializer_list<std::string_view> names) {
  std::string out;
  for (auto n : names) {
    if (!out.empty()) out += ", ";
    out += n;
  }
  return out;
}

// Reads typed values out of toml tables and turns every problem into a WorldError that
// names the file, the line (when toml++ knows it) and the full key.
class Reader {
 public:
  explicit Reader(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void fail(const toml::node* node, const std::string& key,
                         const std::string& what) const {
    std::string where = source_;
    if (node != nullptr && node->source().begin.line > 0) {
      where += fmt::format(":{}", node->source().begin.line);
    }
    throw WorldError(fmt::format("{}: {}: {}", where, key, what));
  }

  // A geometric error found after parsing; line is that of the key (0 when the key was
  // not in the file, e.g. a defaulted start).
  [[noreturn]] void fail_geometry(const std::string& key, int line, const std::string& what) const {
    if (line > 0) throw WorldError(fmt::format("{}:{}: {}: {}", source_, line, key, what));
    throw WorldError(fmt::format("{}: {}: {}", source_, key, what));
  }

  void check_keys(const toml::table& table, const std::string& prefix,
                  std::initializer_list<std::string_view> allowed) const {
    for (auto&& [k, v] : table) {
      if (std::find(allowed.begin(), allowed.end(), k.str()) == allowed.end()) {
        fail(&v, join_key(prefix, k.str()),
             fmt::format("unknown key (expected one of: {})", join(allowed)));
      }
    }
  }

  std::optional<double> number(const toml::table& t, const std::string& prefix,
                               std::string_view key, double min, double max,
                               bool min_exclusive = false) const {
    const toml::node* n = t.get(key);
    if (n == nullptr) return std::nullopt;
    return as_number(*n, join_key(prefix, key), min, max, min_exclusive);
  }

  double as_number(const toml::node& n, const std::string& key, double min, double max,
                   bool min_exclusive = false) const {
    double v = 0.0;
    if (auto d = n.as_floating_point()) {
      v = d->get();
    } else if (auto i = n.as_integer()) {
      v = static_cast<double>(i->get());
    } else {
      fail(&n, key, fmt::format("wrong type {} (expected a number)", type_name(n)));
    }
    if (!std::isfinite(v) || v < min || v > max || (min_exclusive && v <= min)) {
      fail(&n, key,
           fmt::format("value {} out of range (expected {}{}, {}]", v, min_exclusive ? "(" : "[",
                       min, max));
    }
    return v;
  }

  std::optional<int64_t> integer(const toml::table& t, const std::string& prefix,
                                 std::string_view key, int64_t min) const {
    const toml::node* n = t.get(key);
    if (n == nullptr) return std::nullopt;
    auto i = n->as_integer();
    if (i == nullptr) {
      fail(n, join_key(prefix, key),
           fmt::format("wrong type {} (expected an integer)", type_name(*n)));
    }
    if (i->get() < min) {
      fail(n, join_key(prefix, key),
           fmt::format("value {} out of range (expected >= {})", i->get(), min));
    }
    return i->get();
  }

  std::optional<std::string> string(const toml::table& t, const std::string& prefix,
                                    std::string_view key) const {
    const toml::node* n = t.get(key);
    if (n == nullptr) return std::nullopt;
    auto s = n->as_string();
    if (s == nullptr) {
      fail(n, join_key(prefix, key),
           fmt::format("wrong type {} (expected a string)", type_name(*n)));
    }
    return s->get();
  }

  // An array of exactly `count` numbers.
  std::optional<std::vector<double>> numbers(const toml::table& t, const std::string& prefix,
                                             std::string_view key, size_t count) const {
    const toml::node* n = t.get(key);
    if (n == nullptr) return std::nullopt;
    return as_numbers(*n, join_key(prefix, key), count);
  }

  std::vector<double> as_numbers(const toml::node& n, const std::string& key, size_t count) const {
    auto arr = n.as_array();
    if (arr == nullptr || arr->size() != count) {
      fail(&n, key,
           fmt::format("wrong type {} (expected an array of {} numbers)",
                       arr == nullptr ? type_name(n) : fmt::format("array of {}", arr->size()),
                       count));
    }
    std::vector<double> out;
    for (size_t i = 0; i < count; ++i) {
      out.push_back(as_number(*arr->get(i), fmt::format("{}[{}]", key, i), -1e6, 1e6));
    }
    return out;
  }

  const toml::table* table(const toml::table& t, std::string_view key) const {
    const toml::node* n = t.get(key);
    if (n == nullptr) return nullptr;
    auto tbl = n->as_table();
    if (tbl == nullptr) {
      fail(n, std::string(key),
           fmt::format("wrong type {} (expected a table [{}])", type_name(*n), key));
    }
    return tbl;
  }

  // [[key]]: an array of tables (absent -> empty).
  std::vector<const toml::table*> tables(const toml::table& t, const std::string& prefix,
                                         std::string_view key) const {
    std::vector<const toml::table*> out;
    const toml::node* n = t.get(key);
    if (n == nullptr) return out;
    auto arr = n->as_array();
    if (arr == nullptr) {
      fail(n, join_key(prefix, key),
           fmt::format("wrong type {} (expected an array of tables [[{}]])", type_name(*n),
                       join_key(prefix, key)));
    }
    for (size_t i = 0; i < arr->size(); ++i) {
      auto tbl = arr->get(i)->as_table();
      if (tbl == nullptr) {
        fail(arr->get(i), fmt::format("{}[{}]", join_key(prefix, key), i),
             fmt::format("wrong type {} (expected a table)", type_name(*arr->get(i))));
      }
      out.push_back(tbl);
    }
    return out;
  }

  static std::string join_key(const std::string& prefix, std::string_view key) {
    return prefix.empty() ? std::string(key) : prefix + "." + std::string(key);
  }

  static std::string type_name(const toml::node& n) {
    switch (n.type()) {
      case toml::node_type::string:
        return "string";
      case toml::node_type::integer:
        return "integer";
      case toml::node_type::floating_point:
        return "float";
      case toml::node_type::boolean:
        return "boolean";
      case toml::node_type::array:
        return "array";
      case toml::node_type::table:
        return "table";
      default:
        return "date/time";
    }
  }

  const std::string& source() const { return source_; }

 private:
  std::string source_;
};

Eigen::Vector2d vec2(const std::vector<double>& v) {
  return {v[0], v[1]};
}

std::string point(const Eigen::Vector2d& p) {
  return fmt::format("({:.3f}, {:.3f})", p.x(), p.y());
}

SurfaceStyle read_style(const Reader& r, const toml::table& t, const std::string& prefix,
                        uint64_t default_seed) {
  SurfaceStyle s;
  s.seed = default_seed;
  if (auto name = r.string(t, prefix, "texture")) {
    if (!parse_texture(*name, &s.texture)) {
      r.fail(t.get("texture"), prefix + ".texture",
             fmt::format("unknown texture '{}' (expected one of: {})", *name,
                         join({"noise", "stripes", "bricks", "checker", "plain", "posters"})));
    }
  }
  if (auto v = r.integer(t, prefix, "seed", 0)) s.seed = static_cast<uint64_t>(*v);
  if (auto v = r.number(t, prefix, "scale", 0.0, 10.0, true)) s.scale_m = *v;
  if (auto v = r.number(t, prefix, "brightness", 0.0, 1.0)) s.brightness = *v;
  if (auto v = r.number(t, prefix, "contrast", 0.0, 1.0)) s.contrast = *v;
  return s;
}

std::string surface_label(const Surface& s) {
  if (s.wall >= 0) return fmt::format("wall[{}]", s.wall);
  return fmt::format("box[{}] (face {})", s.box, s.face);
}

// Source lines of the keys geometric validation refers to.
struct KeyLines {
  int start = 0;
  int route = 0;
  std::vector<int> route_points;
  int goal = 0;
};

int line_of(const toml::node* n) {
  return n != nullptr ? static_cast<int>(n->source().begin.line) : 0;
}

void validate_geometry(const Reader& r, const World& w, const WorldOptions& options,
                       const KeyLines& lines) {
  const GroundTruth teach(w, Phase::kTeach);
  const GroundTruth repeat(w, Phase::kRepeat);
  const Eigen::Vector2d start(w.start.x, w.start.y);

  if (int box = teach.box_containing(start); box >= 0) {
    r.fail_geometry("robot.start", lines.start,
                    fmt::format("start {} lies inside box[{}]", point(start), box));
  }
  const double half_width = 0.5 * options.robot_width_m;
  if (auto near = teach.nearest_surface(start); near.index >= 0 && near.distance < half_width) {
    r.fail_geometry(
        "robot.start", lines.start,
        fmt::format("start {} is {:.3f} m from {}, closer than half the robot "
                    "width ({:.3f} m)",
                    point(start), near.distance,
                    surface_label(teach.surfaces()[static_cast<size_t>(near.index)]), half_width));
  }

  std::vector<Eigen::Vector2d> legs;
  if ((w.route.front() - start).norm() > 1e-3) legs.push_back(start);
  legs.insert(legs.end(), w.route.begin(), w.route.end());
  for (size_t i = 0; i < w.route.size(); ++i) {
    if (int box = teach.box_containing(w.route[i]); box >= 0) {
      r.fail_geometry(fmt::format("teach.route[{}]", i),
                      i < lines.route_points.size() ? lines.route_points[i] : lines.route,
                      fmt::format("route point {} lies inside box[{}]", point(w.route[i]), box));
    }
  }
  for (size_t i = 0; i + 1 < legs.size(); ++i) {
    for (const Surface& s : teach.surfaces()) {
      if (segments_intersect(legs[i], legs[i + 1], s.a, s.b)) {
        // legs[i + 1] is a route point; name the line of the leg's end.
        const size_t end = legs.size() > w.route.size() ? i : i + 1;
        r.fail_geometry(
            fmt::format("teach.route[{}]", end),
            end < lines.route_points.size() ? lines.route_points[end] : lines.route,
            fmt::format("the leg from {} to {} crosses {} from {} to {}", point(legs[i]),
                        point(legs[i + 1]), surface_label(s), point(s.a), point(s.b)));
      }
    }
  }

  if (int box = repeat.box_containing(w.goal); box >= 0) {
    r.fail_geometry(
        "repeat.goal", lines.goal,
        fmt::format("goal {} lies inside box[{}] (as placed for repeat)", point(w.goal), box));
  }
}

}  // namespace

bool parse_texture(std::string_view name, Texture* out) {
  for (size_t i = 0; i < kTextureNames.size(); ++i) {
    if (kTextureNames[i] == name) {
      *out = static_cast<Texture>(i);
      return true;
    }
  }
  return false;
}

std::string_view texture_name(Texture t) {
  return kTextureNames[static_cast<size_t>(t)];
}

Rectangle World::box_rectangle(size_t index, Phase phase) const {
  const BoxSpec& b = boxes.at(index);
  Eigen::Vector2d c = b.center;
  if (phase == Phase::kRepeat) {
    for (const BoxMove& m : moves) {
      if (static_cast<size_t>(m.box) == index) c += m.offset;
    }
  }
  return Rectangle::from_center(c, b.size, b.yaw_rad);
}

std::vector<Surface> World::surfaces(Phase phase) const {
  std::vector<Surface> out;
  out.reserve(walls.size() + 4 * boxes.size());
  for (size_t i = 0; i < walls.size(); ++i) {
    const WallSpec& w = walls[i];
    out.push_back(Surface{w.from, w.to, w.height_m, w.style, static_cast<int>(i), -1, -1});
  }
  for (size_t i = 0; i < boxes.size(); ++i) {
    const Rectangle rect = box_rectangle(i, phase);
    for (int f = 0; f < 4; ++f) {
      SurfaceStyle style = boxes[i].style;
      // Each face gets its own pattern, fixed to the box (it moves with it).
      style.seed = boxes[i].style.seed * 4 + static_cast<uint64_t>(f);
      out.push_back(Surface{rect.corners[static_cast<size_t>(f)],
                            rect.corners[static_cast<size_t>((f + 1) % 4)], boxes[i].height_m,
                            style, -1, static_cast<int>(i), f});
    }
  }
  return out;
}

World parse_world(std::string_view toml_text, std::string_view source,
                  const WorldOptions& options) {
  const Reader r{std::string(source)};
  toml::table root;
  try {
    root = toml::parse(toml_text, source);
  } catch (const toml::parse_error& e) {
    throw WorldError(fmt::format("{}:{}: TOML syntax error: {}", source, e.source().begin.line,
                                 e.description()));
  }

  World w;
  KeyLines lines;
  w.source = std::string(source);
  r.check_keys(root, "",
               {"name", "wall_height", "light", "floor_brightness", "ceiling_brightness", "wall",
                "box", "robot", "teach", "repeat"});
  w.name = r.string(root, "", "name")
               .value_or(std::filesystem::path(std::string(source)).stem().string());
  w.wall_height_m = r.number(root, "", "wall_height", 0.0, 100.0, true).value_or(2.4);
  w.light = r.number(root, "", "light", 0.0, 10.0).value_or(1.0);
  w.floor_brightness = r.number(root, "", "floor_brightness", 0.0, 1.0).value_or(0.35);
  w.ceiling_brightness = r.number(root, "", "ceiling_brightness", 0.0, 1.0).value_or(0.8);

  const auto walls = r.tables(root, "", "wall");
  for (size_t i = 0; i < walls.size(); ++i) {
    const toml::table& t = *walls[i];
    const std::string p = fmt::format("wall[{}]", i);
    r.check_keys(t, p,
                 {"from", "to", "texture", "seed", "scale", "brightness", "contrast", "height"});
    WallSpec s;
    auto from = r.numbers(t, p, "from", 2);
    auto to = r.numbers(t, p, "to", 2);
    if (!from) r.fail(&t, p + ".from", "missing (expected [x, y] in m)");
    if (!to) r.fail(&t, p + ".to", "missing (expected [x, y] in m)");
    s.from = vec2(*from);
    s.to = vec2(*to);
    if ((s.to - s.from).norm() < 1e-6) {
      r.fail(t.get("to"), p + ".to", "the wall has zero length (from == to)");
    }
    s.height_m = r.number(t, p, "height", 0.0, 100.0, true).value_or(w.wall_height_m);
    s.style = read_style(r, t, p, 1 + i);
    w.walls.push_back(s);
  }

  const auto boxes = r.tables(root, "", "box");
  for (size_t i = 0; i < boxes.size(); ++i) {
    const toml::table& t = *boxes[i];
    const std::string p = fmt::format("box[{}]", i);
    r.check_keys(
        t, p,
        {"center", "size", "yaw", "height", "texture", "seed", "scale", "brightness", "contrast"});
    BoxSpec b;
    auto center = r.numbers(t, p, "center", 2);
    auto size = r.numbers(t, p, "size", 2);
    if (!center) r.fail(&t, p + ".center", "missing (expected [x, y] in m)");
    if (!size) r.fail(&t, p + ".size", "missing (expected [size_x, size_y] in m)");
    b.center = vec2(*center);
    b.size = vec2(*size);
    if (b.size.x() <= 0.0 || b.size.y() <= 0.0) {
      r.fail(t.get("size"), p + ".size", "both extents must be > 0 m");
    }
    b.yaw_rad = r.number(t, p, "yaw", -360.0, 360.0).value_or(0.0) * kDegToRad;
    b.height_m = r.number(t, p, "height", 0.0, 100.0, true).value_or(w.wall_height_m);
    b.style = read_style(r, t, p, 1001 + i);
    w.boxes.push_back(b);
  }

  // [teach] first: the start pose defaults to the first route point.
  if (const toml::table* t = r.table(root, "teach")) {
    r.check_keys(*t, "teach", {"route", "speed", "pan"});
    const toml::node* n = t->get("route");
    if (n == nullptr) r.fail(t, "teach.route", "missing (expected [[x, y], ...] in m)");
    auto arr = n->as_array();
    if (arr == nullptr) {
      r.fail(n, "teach.route",
             fmt::format("wrong type {} (expected an array of [x, y] points)", r.type_name(*n)));
    }
    if (arr->empty()) r.fail(n, "teach.route", "empty route (expected at least one point)");
    lines.route = line_of(n);
    for (size_t i = 0; i < arr->size(); ++i) {
      w.route.push_back(vec2(r.as_numbers(*arr->get(i), fmt::format("teach.route[{}]", i), 2)));
      lines.route_points.push_back(line_of(arr->get(i)));
    }
    w.teach_speed_mps = r.number(*t, "teach", "speed", 0.0, 5.0, true).value_or(0.5);
    if (auto pan = r.string(*t, "teach", "pan")) {
      if (*pan == "sweep") {
        w.teach_pan = PanMode::kSweep;
      } else if (*pan == "forward") {
        w.teach_pan = PanMode::kForward;
      } else {
        r.fail(t->get("pan"), "teach.pan",
               fmt::format("unknown pan mode '{}' (expected one of: sweep, forward)", *pan));
      }
    }
  }

  bool explicit_start = false;
  if (const toml::table* t = r.table(root, "robot")) {
    r.check_keys(*t, "robot", {"start"});
    if (auto s = r.numbers(*t, "robot", "start", 3)) {
      w.start = Pose2{(*s)[0], (*s)[1], wrap_angle((*s)[2] * kDegToRad)};
      explicit_start = true;
      lines.start = line_of(t->get("start"));
    }
  }
  if (!explicit_start) {
    if (w.route.empty()) {
      r.fail(nullptr, "robot.start", "missing: give [robot] start or a [teach] route");
    }
    // Without an explicit start the scooter stands on the first route point, facing along
    // the first leg.
    w.start = Pose2{w.route[0].x(), w.route[0].y(), 0.0};
    if (w.route.size() >= 2) {
      const Eigen::Vector2d d = w.route[1] - w.route[0];
      w.start.theta = std::atan2(d.y(), d.x());
    }
  }
  if (w.route.empty()) w.route.push_back(Eigen::Vector2d(w.start.x, w.start.y));

  w.goal = w.route.back();
  w.repeat_light = w.light;
  if (const toml::table* t = r.table(root, "repeat")) {
    r.check_keys(*t, "repeat", {"goal", "light", "move"});
    if (auto g = r.numbers(*t, "repeat", "goal", 2)) {
      w.goal = vec2(*g);
      lines.goal = line_of(t->get("goal"));
    }
    w.repeat_light = r.number(*t, "repeat", "light", 0.0, 10.0).value_or(w.light);
    const auto moves = r.tables(*t, "repeat", "move");
    for (size_t i = 0; i < moves.size(); ++i) {
      const std::string p = fmt::format("repeat.move[{}]", i);
      r.check_keys(*moves[i], p, {"box", "offset"});
      auto box = r.integer(*moves[i], p, "box", 0);
      if (!box) r.fail(moves[i], p + ".box", "missing (expected a 0-based index into [[box]])");
      if (*box >= static_cast<int64_t>(w.boxes.size())) {
        r.fail(moves[i]->get("box"), p + ".box",
               fmt::format("index {} out of range (the world has {} boxes, 0-based)", *box,
                           w.boxes.size()));
      }
      auto offset = r.numbers(*moves[i], p, "offset", 2);
      if (!offset) r.fail(moves[i], p + ".offset", "missing (expected [dx, dy] in m)");
      w.moves.push_back(BoxMove{static_cast<int>(*box), vec2(*offset)});
    }
  }

  validate_geometry(r, w, options, lines);
  return w;
}

World load_world(const std::filesystem::path& file, const WorldOptions& options) {
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    throw WorldError(
        fmt::format("{}: cannot open the world file ({})", file.string(), std::strerror(errno)));
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_world(ss.str(), file.string(), options);
}

std::vector<Pose2> route_poses(const World& world, double step_m) {
  std::vector<Pose2> poses;
  for (std::size_t i = 0; i + 1 < world.route.size(); ++i) {
    const Eigen::Vector2d a = world.route[i], b = world.route[i + 1];
    const double length = (b - a).norm();
    const double heading = std::atan2(b.y() - a.y(), b.x() - a.x());
    for (double s = 0.0; s < length; s += step_m) {
      const Eigen::Vector2d p = a + (b - a) * (s / length);
      poses.push_back({p.x(), p.y(), heading});
    }
  }
  return poses;
}

}  // namespace scooter::sim
