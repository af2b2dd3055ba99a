// A recording opened for replay (docs/recording-format.md): manifest.json read and checked
// (format, version), and each file's size and CRC-32 checked against it before use. Start-up
// only: everything here allocates and reads files.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace scooter::drivers::replay {

// A recording that is missing, corrupt, truncated or of an unknown version; the message
// names the directory, the file (and line) and what was expected.
class RecordingError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct RecordedFile {
  uint64_t bytes = 0;
  uint32_t crc = 0;
};

class Recording {
 public:
  // Reads and checks DIR/manifest.json. Throws RecordingError.
  explicit Recording(std::string directory);

  const std::string& directory() const { return directory_; }
  int64_t start_time_ns() const { return start_time_ns_; }
  int64_t end_time_ns() const { return end_time_ns_; }
  // can.log time - the recorded loop's time.
  int64_t can_log_time_offset_ns() const { return can_log_time_offset_ns_; }
  int frame_width() const { return frame_width_; }
  int frame_height() const { return frame_height_; }
  uint64_t frames_written() const { return frames_written_; }
  uint64_t can_rx() const { return can_rx_; }
  uint64_t can_tx() const { return can_tx_; }

  // The bytes of one file (a name relative to the directory, e.g. "frames/index.csv") after
  // checking that the manifest lists it and that its size and CRC-32 match. Throws
  // RecordingError naming the file.
  std::vector<uint8_t> read_checked(const std::string& name) const;
  bool lists(const std::string& name) const { return files_.count(name) != 0; }
  // A text file read as read_checked does, whose last line must end in a newline (else it was
  // truncated): line(number, text) for each line, numbered from 1, without its newline.
  // Returns the number of lines; `bytes`, if given, receives the file's size first.
  uint64_t read_lines(const std::string& name,
                      const std::function<void(uint64_t, std::string_view)>& line,
                      const std::function<void(std::size_t)>& bytes = {}) const;

  // "recording DIR: " for messages.
  std::string where() const { return "recording " + directory_ + ": "; }

 private:
  std::string directory_;
  int64_t start_time_ns_ = 0;
  int64_t end_time_ns_ = 0;
  int64_t can_log_time_offset_ns_ = 0;
  int frame_width_ = 0;
  int frame_height_ = 0;
  uint64_t frames_written_ = 0;
  uint64_t can_rx_ = 0;
  uint64_t can_tx_ = 0;
  std::map<std::string, RecordedFile> files_;
};

}  // namespace scooter::drivers::replay
