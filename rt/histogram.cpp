// The log-spaced latency histogram (see histogram.hpp).
#include "rt/histogram.hpp"

#include <algorithm>
#include <bit>
#include <cmath>

namespace scooter::rt {

int Histogram::bucket_index(int64_t value_ns) {
  if (value_ns < kSubBuckets) return value_ns < 0 ? 0 : static_cast<int>(value_ns);
  const auto value = static_cast<uint64_t>(value_ns);
  const int msb = 63 - std::countl_zero(value);
  if (msb >= kTopBit) return kBuckets - 1;
  const int shift = msb - kSubBucketBits;
  const auto mantissa = static_cast<int>((value >> shift) & (kSubBuckets - 1));
  return kSubBuckets * (shift + 1) + mantissa;
}

int64_t Histogram::bucket_lower_ns(int index) {
  if (index < kSubBuckets) return index;
  const int shift = index / kSubBuckets - 1;
  const int mantissa = index % kSubBuckets;
  return static_cast<int64_t>(kSubBuckets + mantissa) << shift;
}

int64_t Histogram::bucket_width_ns(int index) {
  return index < kSubBuckets ? 1 : int64_t{1} << (index / kSubBuckets - 1);
}

void Histogram::record(int64_t value_ns) {
  value_ns = std::max<int64_t>(value_ns, 0);
  ++counts_[static_cast<size_t>(bucket_index(value_ns))];
  if (count_ == 0) {
    min_ = max_ = value_ns;
  } else {
    min_ = std::min(min_, value_ns);
    max_ = std::max(max_, value_ns);
  }
  ++count_;
  const auto x = static_cast<double>(value_ns);
  const double delta = x - mean_;
  mean_ += delta / static_cast<double>(count_);
  m2_ += delta * (x - mean_);
}

void Histogram::reset() {
  *this = Histogram{};
}

double Histogram::stddev_ns() const {
  return count_ < 2 ? 0.0 : std::sqrt(m2_ / static_cast<double>(count_ - 1));
}

int64_t Histogram::percentile_ns(double q) const {
  if (count_ == 0) return 0;
  q = std::clamp(q, 0.0, 1.0);
  const auto rank =
      std::max<uint64_t>(1, static_cast<uint64_t>(std::ceil(q * static_cast<double>(count_))));
  uint64_t below = 0;
  for (int i = 0; i < kBuckets; ++i) {
    const uint64_t in_bucket = counts_[static_cast<size_t>(i)];
    if (below + in_bucket >= rank) {
      // Spread the bucket's values evenly over its width and take the rank's share.
      const double fraction =
          (static_cast<double>(rank - below) - 0.5) / static_cast<double>(in_bucket);
      const auto value =
          bucket_lower_ns(i) +
          static_cast<int64_t>(std::floor(fraction * static_cast<double>(bucket_width_ns(i))));
      return std::clamp(value, min_, max_);
    }
    below += in_bucket;
  }
  return max_;
}

LatencySummary Histogram::summary() const {
  LatencySummary s;
  s.count = count_;
  s.min_ns = min_ns();
  s.p50_ns = percentile_ns(0.50);
  s.p99_ns = percentile_ns(0.99);
  s.p999_ns = percentile_ns(0.999);
  s.max_ns = max_ns();
  s.mean_ns = mean_;
  s.stddev_ns = stddev_ns();
  return s;
}

}  // namespace scooter::rt
