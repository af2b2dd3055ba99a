// The black box ring, its dump and its files (see black_box.hpp).
#include "app/black_box.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <ctime>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <system_error>

#include "rt/atomic_file.hpp"

namespace scooter::app {

BlackBox::BlackBox(std::size_t capacity) : ring_(capacity) {
  dump_.records.resize(capacity);
}

void BlackBox::record(const BlackBoxRecord& r) {
  if (ring_.empty()) return;
  ring_[next_] = r;
  next_ = (next_ + 1) % ring_.size();
  size_ = std::min(size_ + 1, ring_.size());
}

bool BlackBox::trigger(const BlackBoxDump& header) {
  if (ring_.empty()) return false;
  if (ready_.load(std::memory_order_acquire)) {
    skipped_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  dump_.cycle = header.cycle;
  dump_.time_ns = header.time_ns;
  dump_.mode = header.mode;
  dump_.cause = header.cause;
  dump_.health_bits = header.health_bits;
  dump_.period_ns = header.period_ns;
  const std::size_t first = (next_ + ring_.size() - size_) % ring_.size();
  for (std::size_t i = 0; i < size_; ++i) dump_.records[i] = ring_[(first + i) % ring_.size()];
  dump_.count = size_;
  dumps_.fetch_add(1, std::memory_order_relaxed);
  ready_.store(true, std::memory_order_release);
  return true;
}

const BlackBoxDump* BlackBox::pending() const {
  return ready_.load(std::memory_order_acquire) ? &dump_ : nullptr;
}

void BlackBox::done() {
  ready_.store(false, std::memory_order_release);
}

namespace {

namespace fs = std::filesystem;
using nlohmann::ordered_json;

ordered_json health_names(uint32_t bits) {
  ordered_json out = ordered_json::array();
  for (int i = 0; i < kHealthCount; ++i) {
    if ((bits >> i) & 1u) out.push_back(to_string(static_cast<Health>(i)));
  }
  return out;
}

std::string lower(std::string_view text) {
  std::string out(text);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

}  // namespace

std::string black_box_json_lines(const BlackBoxDump& d, const std::vector<std::string>& stages) {
  std::string out;
  ordered_json header;
  header["black_box"] = 1;
  header["mode"] = to_string(d.mode);
  header["cause"] = to_string(d.cause);
  header["health"] = health_names(d.health_bits);
  header["cycle"] = d.cycle;
  header["time_ns"] = d.time_ns;
  header["period_ms"] = static_cast<double>(d.period_ns) * 1e-6;
  header["records"] = d.count;
  header["stages"] = stages;
  out += header.dump() + "\n";
  for (std::size_t i = 0; i < d.count; ++i) {
    const BlackBoxRecord& r = d.records[i];
    ordered_json line;
    line["cycle"] = r.cycle;
    line["t_ns"] = r.time_ns;
    line["mode"] = to_string(r.mode);
    line["health_bits"] = r.health_bits;
    line["action"] = to_string(r.action);
    line["pose"] = {r.x_m, r.y_m, r.theta_rad};
    line["cov_trace"] = r.covariance_trace;
    line["pan_rad"] = r.pan_rad;
    line["travel_m"] = r.travel_m;
    line["odometry_age_ms"] = r.odometry_age_ns >= 0
                                  ? ordered_json(static_cast<double>(r.odometry_age_ns) * 1e-6)
                                  : ordered_json(nullptr);
    line["drive"] = {{"speed_m_s", r.speed_m_s},
                     {"steering_rad", r.steering_rad},
                     {"enable", r.enable},
                     {"brake", r.brake}};
    line["head_target_rad"] = r.target_pan_rad;
    line["cross_track_m"] = r.cross_track_m;
    line["map_points"] = r.map_points;
    line["deadline_missed"] = r.deadline_missed;
    ordered_json times = ordered_json::object();
    for (std::size_t s = 0; s < stages.size() && s < kBlackBoxStages; ++s) {
      times[stages[s]] = r.stage_ns[s] >= 0
                             ? ordered_json(static_cast<double>(r.stage_ns[s]) * 1e-6)
                             : ordered_json(nullptr);
    }
    line["stage_ms"] = std::move(times);
    out += line.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
  }
  return out;
}

std::string write_black_box(const BlackBoxDump& dump, const std::vector<std::string>& stages,
                            const std::string& dir, std::size_t keep) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) {
    throw std::runtime_error(
        fmt::format("black box: cannot create the directory {}: {}", dir, ec.message()));
  }
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char stamp[32];
  std::strftime(stamp, sizeof(stamp), "%Y%m%dT%H%M%SZ", &utc);
  const std::string file = (fs::path(dir) / fmt::format("blackbox-{}-c{:010d}-{}.jsonl", stamp,
                                                        dump.cycle, lower(to_string(dump.mode))))
                               .string();
  const std::string text = black_box_json_lines(dump, stages);
  try {
    rt::write_file_atomically(file, {reinterpret_cast<const uint8_t*>(text.data()), text.size()});
  } catch (const std::system_error& e) {
    throw std::runtime_error(fmt::format("black box: {}", e.what()));
  }
  // The newest `keep` stay; names sort by time (then cycle).
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.starts_with("blackbox-") && name.ends_with(".jsonl")) files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  for (std::size_t i = 0; i + keep < files.size(); ++i) fs::remove(files[i], ec);
  return file;
}

}  // namespace scooter::app
