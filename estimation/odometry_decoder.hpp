// Turns the ECU's wrapping int32 front-wheel counter (0.1 mm per tick, DESIGN.md section 4)
// into travel per cycle for the motion model, and rejects a jump no scooter can make in
// one cycle so a corrupted or reset counter cannot teleport the estimate.
#pragma once

#include <cstdint>

namespace scooter::estimation {

struct OdometryParams {
  double metres_per_tick = 1.0e-4;  // 0.1 mm
  double max_step_m = 0.5;          // largest plausible |travel| between two decodes
};

class OdometryDecoder {
 public:
  enum class Status : uint8_t {
    kFirst,         // first counter seen: it becomes the reference, travel 0
    kOk,            // travel decoded (wrap handled)
    kRejectedJump,  // |travel| over max_step_m: travel 0, reference kept, fault to raise
  };
  struct Step {
    double travel_m = 0.0;
    Status status = Status::kFirst;
  };

  // Throws std::invalid_argument naming the parameter if one is out of range.
  explicit OdometryDecoder(const OdometryParams& params);

  // One decode per cycle with the newest counter. The difference is taken modulo 2^32,
  // so the wrap from INT32_MAX to INT32_MIN is an ordinary small step.
  Step decode(int32_t counter);

  // Forget the reference (after a fault reset): the next counter is taken as kFirst.
  void reset() { has_reference_ = false; }

  uint64_t rejected_jumps() const { return rejected_jumps_; }

 private:
  OdometryParams params_;
  int64_t max_step_ticks_;
  uint32_t reference_ = 0;
  bool has_reference_ = false;
  uint64_t rejected_jumps_ = 0;
};

}  // namespace scooter::estimation
