// Wrap-safe decoding of the front-wheel counter with an impossible-jump check.
#include "estimation/odometry_decoder.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace scooter::estimation {

OdometryDecoder::OdometryDecoder(const OdometryParams& params) : params_(params) {
  if (!(std::isfinite(params.metres_per_tick) && params.metres_per_tick > 0.0)) {
    throw std::invalid_argument("odometry decoder: metres_per_tick must be > 0, got " +
                                std::to_string(params.metres_per_tick));
  }
  if (!(std::isfinite(params.max_step_m) && params.max_step_m > 0.0 &&
        params.max_step_m / params.metres_per_tick < 2.0e9)) {
    throw std::invalid_argument(
        "odometry decoder: max_step_m must be > 0 and below 2^31 ticks, got " +
        std::to_string(params.max_step_m));
  }
  max_step_ticks_ = static_cast<int64_t>(std::floor(params.max_step_m / params.metres_per_tick));
}

OdometryDecoder::Step OdometryDecoder::decode(int32_t counter) {
  const auto raw = static_cast<uint32_t>(counter);
  if (!has_reference_) {
    reference_ = raw;
    has_reference_ = true;
    return {0.0, Status::kFirst};
  }
  // Two's-complement difference modulo 2^32: correct across the wrap.
  const auto delta = static_cast<int32_t>(raw - reference_);
  const int64_t ticks = delta;
  if (ticks > max_step_ticks_ || ticks < -max_step_ticks_) {
    ++rejected_jumps_;
    return {0.0, Status::kRejectedJump};
  }
  reference_ = raw;
  return {static_cast<double>(ticks) * params_.metres_per_tick, Status::kOk};
}

}  // namespace scooter::estimation
