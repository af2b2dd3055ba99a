// Whole-file reads and atomic replacement of a file (DESIGN.md section 11): the new
// content goes to a temporary file in the same directory, is fsync'ed, renamed over the
// target and the directory is fsync'ed, so a crash leaves either the old or the new file.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace scooter::rt {

// Throws std::system_error whose message names the path and the step that failed. On
// failure the target is untouched and the temporary file is removed.
void write_file_atomically(const std::string& path, std::span<const uint8_t> bytes);

// Throws std::system_error naming the path.
std::vector<uint8_t> read_file(const std::string& path);

}  // namespace scooter::rt
