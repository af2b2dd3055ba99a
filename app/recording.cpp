// Recorder options from the configuration (see recording.hpp).
#include "app/recording.hpp"

namespace scooter::app {

drivers::RecorderOptions recorder_options(const config::Config& config, std::string directory) {
  drivers::RecorderOptions o;
  o.directory = std::move(directory);
  o.can_interface = config.get_string("record.can_interface");
  o.can_queue_frames = static_cast<size_t>(config.get_int("record.can_queue_frames"));
  o.frame_slots = static_cast<size_t>(config.get_int("record.frame_slots"));
  o.png_compression = static_cast<int>(config.get_int("record.png_compression"));
  o.config_toml = config.to_toml();
  return o;
}

}  // namespace scooter::app
