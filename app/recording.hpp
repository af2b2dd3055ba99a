// The recorder's options from the configuration (the record.* keys, the effective config as
// config.toml): shared by scooterd --record and scooter-sim --record.
#pragma once

#include <string>

#include "config/config.hpp"
#include "drivers/recorder.hpp"

namespace scooter::app {

drivers::RecorderOptions recorder_options(const config::Config& config, std::string directory);

}  // namespace scooter::app
