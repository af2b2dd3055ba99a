// Pairs left and right camera frames by their buffer timestamps: a left and a right frame
// closer than the tolerance are one stereo pair. Only the newest pair is kept; older pairs
// are dropped and frames that can no longer find a partner are pairing failures. Pure
// bookkeeping on buffer indices, preallocated in reset(): nothing allocates while streaming.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

namespace scooter::drivers::v4l2 {

enum class Side : uint8_t { kLeft = 0, kRight = 1 };

struct HeldFrame {
  uint32_t index = 0;  // the device's buffer index
  int64_t timestamp_ns = 0;
  uint32_t sequence = 0;
};

struct FramePair {
  HeldFrame left;
  HeldFrame right;
  uint64_t number = 0;  // 1 for the first pair formed, counting dropped pairs too
  // The pair's time: the middle of the two exposures' timestamps.
  int64_t timestamp_ns() const {
    return left.timestamp_ns + (right.timestamp_ns - left.timestamp_ns) / 2;
  }
};

class FramePairer {
 public:
  // capacity_per_side: how many buffers of one camera may be held at once (pending pair
  // included); keep it below the buffer count so the driver always has one queued.
  // Held frames are forgotten (release_all() them first); the counters carry on.
  void reset(size_t capacity_per_side, int64_t tolerance_ns);

  // A frame arrived (per side in timestamp order). May release held frames.
  void add(Side side, const HeldFrame& frame);
  // Takes the newest pair (its buffers are the caller's to requeue); nullopt when none.
  std::optional<FramePair> take();
  // Returns every held frame (stop, device lost).
  void release_all();

  // Buffers the caller must requeue, filled by add() and release_all(); clear after use.
  struct Released {
    Side side;
    uint32_t index;
  };
  const std::vector<Released>& released() const { return released_; }
  void clear_released() { released_.clear(); }

  uint64_t dropped_pairs() const { return dropped_pairs_; }
  uint64_t pairing_failures() const { return pairing_failures_; }
  uint64_t pairs_formed() const { return pairs_formed_; }
  size_t held(Side side) const { return waiting_[static_cast<size_t>(side)].size(); }
  bool has_pair() const { return pending_.has_value(); }

 private:
  void match();
  void release(Side side, const HeldFrame& frame);

  int64_t tolerance_ns_ = 0;
  size_t capacity_ = 1;
  std::vector<HeldFrame> waiting_[2];
  std::optional<FramePair> pending_;
  std::vector<Released> released_;
  uint64_t pairs_formed_ = 0;
  uint64_t dropped_pairs_ = 0;
  uint64_t pairing_failures_ = 0;
};

}  // namespace scooter::drivers::v4l2
