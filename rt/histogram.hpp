// Fixed-bucket latency histogram for the loop: records without allocating or locking,
// and answers min/percentiles/max/mean/standard deviation. Buckets are log-spaced in
// the manner of HdrHistogram: 16 linear sub-buckets per power of two, so a value is
// placed with at most 1/16 (6.25 %) relative error, from 1 ns up to 2^31 ns (2.1 s).
#pragma once

#include <array>
#include <cstdint>

namespace scooter::rt {

struct LatencySummary {
  uint64_t count = 0;
  int64_t min_ns = 0;
  int64_t p50_ns = 0;
  int64_t p99_ns = 0;
  int64_t p999_ns = 0;
  int64_t max_ns = 0;
  double mean_ns = 0.0;
  double stddev_ns = 0.0;
};

class Histogram {
 public:
  static constexpr int kSubBucketBits = 4;
  static constexpr int kSubBuckets = 1 << kSubBucketBits;
  static constexpr int kTopBit = 31;  // values >= 2^31 ns land in the last bucket
  static constexpr int kBuckets = kSubBuckets * (kTopBit - kSubBucketBits + 1);

  // Negative values count as 0. Min, max, mean and deviation are exact; percentiles
  // are interpolated within their bucket.
  void record(int64_t value_ns);
  void reset();

  uint64_t count() const { return count_; }
  int64_t min_ns() const { return count_ == 0 ? 0 : min_; }
  int64_t max_ns() const { return count_ == 0 ? 0 : max_; }
  double mean_ns() const { return mean_; }
  double stddev_ns() const;
  // q in [0, 1]; 0 when empty.
  int64_t percentile_ns(double q) const;
  LatencySummary summary() const;

  static int bucket_index(int64_t value_ns);
  static int64_t bucket_lower_ns(int index);
  static int64_t bucket_width_ns(int index);

 private:
  std::array<uint64_t, kBuckets> counts_{};
  uint64_t count_ = 0;
  int64_t min_ = 0;
  int64_t max_ = 0;
  double mean_ = 0.0;  // Welford's running mean and sum of squared deviations
  double m2_ = 0.0;
};

}  // namespace scooter::rt
