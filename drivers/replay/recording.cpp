// Opening and checking a recording (see recording.hpp).
#include "drivers/replay/recording.hpp"

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "drivers/recorder.hpp"
#include "rt/atomic_file.hpp"
#include "rt/crc32.hpp"

namespace scooter::drivers::replay {
namespace {

std::string crc_hex(uint32_t crc) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "%08x", crc);
  return buf;
}

}  // namespace

Recording::Recording(std::string directory) : directory_(std::move(directory)) {
  const std::string path = directory_ + "/manifest.json";
  std::error_code ec;
  if (!std::filesystem::is_directory(directory_, ec)) {
    throw RecordingError(where() + "not a directory");
  }
  if (!std::filesystem::exists(path, ec)) {
    throw RecordingError(where() +
                         "manifest.json is missing (the recording was not finished, or this is "
                         "not a recording)");
  }
  std::vector<uint8_t> bytes;
  try {
    bytes = rt::read_file(path);
  } catch (const std::exception& e) {
    throw RecordingError(where() + e.what());
  }
  nlohmann::json m;
  try {
    m = nlohmann::json::parse(bytes.begin(), bytes.end());
  } catch (const nlohmann::json::exception& e) {
    throw RecordingError(where() + "manifest.json is not valid JSON: " + e.what());
  }
  try {
    if (!m.is_object() || m.value("format", std::string()) != kRecordingFormat) {
      throw RecordingError(where() + "manifest.json: format is not \"" +
                           std::string(kRecordingFormat) + "\"");
    }
    const int version = m.at("version").get<int>();
    if (version != kRecordingVersion) {
      throw RecordingError(where() + "manifest.json: version " + std::to_string(version) +
                           " is not known (this build reads version " +
                           std::to_string(kRecordingVersion) + ")");
    }
    start_time_ns_ = m.at("start_time_ns").get<int64_t>();
    end_time_ns_ = m.at("end_time_ns").get<int64_t>();
    can_log_time_offset_ns_ = m.at("can_log_time_offset_ns").get<int64_t>();
    frame_width_ = m.at("frame_width").get<int>();
    frame_height_ = m.at("frame_height").get<int>();
    const auto& counts = m.at("counts");
    frames_written_ = counts.at("frames_written").get<uint64_t>();
    can_rx_ = counts.at("can_rx").get<uint64_t>();
    can_tx_ = counts.at("can_tx").get<uint64_t>();
    for (const auto& [name, entry] : m.at("files").items()) {
      RecordedFile f;
      f.bytes = entry.at("bytes").get<uint64_t>();
      const std::string crc = entry.at("crc32").get<std::string>();
      size_t used = 0;
      const unsigned long value = crc.size() == 8 ? std::stoul(crc, &used, 16) : 0;
      if (used != 8) {
        throw RecordingError(where() + "manifest.json: crc32 of " + name + " is '" + crc +
                             "', expected 8 hex digits");
      }
      f.crc = static_cast<uint32_t>(value);
      files_[name] = f;
    }
  } catch (const nlohmann::json::exception& e) {
    throw RecordingError(where() +
                         "manifest.json: a key is missing or of the wrong type: " + e.what());
  } catch (const std::invalid_argument&) {
    throw RecordingError(where() + "manifest.json: a crc32 is not hexadecimal");
  }
  if (start_time_ns_ > end_time_ns_) {
    throw RecordingError(where() + "manifest.json: start_time_ns is after end_time_ns");
  }
  for (const char* required : {"can.log", "config.toml", "frames/index.csv"}) {
    if (!lists(required)) {
      throw RecordingError(where() + "manifest.json does not list " + std::string(required));
    }
  }
}

std::vector<uint8_t> Recording::read_checked(const std::string& name) const {
  const auto it = files_.find(name);
  if (it == files_.end()) {
    throw RecordingError(where() + name + " is not listed in manifest.json");
  }
  const std::string path = directory_ + "/" + name;
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    throw RecordingError(where() + name + " is missing");
  }
  std::vector<uint8_t> bytes;
  try {
    bytes = rt::read_file(path);
  } catch (const std::exception& e) {
    throw RecordingError(where() + e.what());
  }
  if (bytes.size() != it->second.bytes) {
    throw RecordingError(where() + name + " has " + std::to_string(bytes.size()) +
                         " bytes, the manifest says " + std::to_string(it->second.bytes) +
                         " (truncated or changed)");
  }
  const uint32_t crc = rt::crc32(bytes);
  if (crc != it->second.crc) {
    throw RecordingError(where() + name + ": CRC-32 " + crc_hex(crc) + ", the manifest says " +
                         crc_hex(it->second.crc) + " (corrupt)");
  }
  return bytes;
}

uint64_t Recording::read_lines(const std::string& name,
                               const std::function<void(uint64_t, std::string_view)>& line,
                               const std::function<void(std::size_t)>& bytes) const {
  const std::vector<uint8_t> data = read_checked(name);
  const std::string_view text(reinterpret_cast<const char*>(data.data()), data.size());
  if (!text.empty() && text.back() != '\n') {
    throw RecordingError(where() + name + ": the last line has no newline (truncated)");
  }
  if (bytes) bytes(data.size());
  uint64_t number = 0;
  std::size_t begin = 0;
  while (begin < text.size()) {
    const std::size_t end = text.find('\n', begin);
    line(++number, text.substr(begin, end - begin));
    begin = end + 1;
  }
  return number;
}

}  // namespace scooter::drivers::replay
