// Timestamp pairing of left and right frames (see frame_pairer.hpp).
#include "drivers/v4l2/frame_pairer.hpp"

namespace scooter::drivers::v4l2 {

void FramePairer::reset(size_t capacity_per_side, int64_t tolerance_ns) {
  capacity_ = capacity_per_side < 1 ? 1 : capacity_per_side;
  tolerance_ns_ = tolerance_ns;
  for (auto& list : waiting_) {
    list.clear();
    list.reserve(capacity_ + 1);
  }
  pending_.reset();
  released_.clear();
  released_.reserve(4 * (capacity_ + 1));
}

void FramePairer::release(Side side, const HeldFrame& frame) {
  released_.push_back(Released{side, frame.index});
}

void FramePairer::add(Side side, const HeldFrame& frame) {
  auto& list = waiting_[static_cast<size_t>(side)];
  list.push_back(frame);
  match();
  // The pending pair holds one buffer per side; keep the total per side within capacity.
  // A pending pair nobody took is older than any waiting frame, so it goes first.
  while (!list.empty() && list.size() + (pending_ ? 1 : 0) > capacity_) {
    if (pending_) {
      ++dropped_pairs_;
      release(Side::kLeft, pending_->left);
      release(Side::kRight, pending_->right);
      pending_.reset();
      continue;
    }
    ++pairing_failures_;
    release(side, list.front());
    list.erase(list.begin());
  }
}

// Walks both lists oldest first. A frame is unmatched for good once the other camera has a
// frame later than it by more than the tolerance (both lists are in timestamp order and a
// camera's frames only get later); frames at the end of one list may still find a partner.
void FramePairer::match() {
  auto& left = waiting_[0];
  auto& right = waiting_[1];
  size_t i = 0;
  size_t j = 0;
  size_t consumed_left = 0;
  size_t consumed_right = 0;
  std::optional<FramePair> newest;
  while (i < left.size() && j < right.size()) {
    const int64_t dt = left[i].timestamp_ns - right[j].timestamp_ns;
    if (dt <= tolerance_ns_ && dt >= -tolerance_ns_) {
      if (newest) {
        ++dropped_pairs_;
        release(Side::kLeft, newest->left);
        release(Side::kRight, newest->right);
      }
      newest = FramePair{left[i], right[j], ++pairs_formed_};
      ++i;
      ++j;
    } else if (dt < 0) {
      ++pairing_failures_;
      release(Side::kLeft, left[i]);
      ++i;
    } else {
      ++pairing_failures_;
      release(Side::kRight, right[j]);
      ++j;
    }
    consumed_left = i;
    consumed_right = j;
  }
  left.erase(left.begin(), left.begin() + static_cast<std::ptrdiff_t>(consumed_left));
  right.erase(right.begin(), right.begin() + static_cast<std::ptrdiff_t>(consumed_right));
  if (newest) {
    if (pending_) {
      ++dropped_pairs_;  // superseded before anyone took it
      release(Side::kLeft, pending_->left);
      release(Side::kRight, pending_->right);
    }
    pending_ = newest;
  }
}

std::optional<FramePair> FramePairer::take() {
  auto pair = pending_;
  pending_.reset();
  return pair;
}

void FramePairer::release_all() {
  if (pending_) {
    release(Side::kLeft, pending_->left);
    release(Side::kRight, pending_->right);
    pending_.reset();
  }
  for (size_t side = 0; side < 2; ++side) {
    for (const auto& frame : waiting_[side]) release(static_cast<Side>(side), frame);
    waiting_[side].clear();
  }
}

}  // namespace scooter::drivers::v4l2
