// What the benchmarks time with: this thread's CPU time (on a shared machine wall time
// measures the neighbours too), the median of repeated runs and percentiles of samples.
#pragma once

#include <time.h>

#include <algorithm>
#include <cstddef>
#include <vector>

namespace scooter::bench {

inline double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

inline double thread_cpu_us() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e6 + static_cast<double>(ts.tv_nsec) * 1e-3;
}

// The median thread CPU time of f(i) for i = 0 .. runs - 1, ms.
template <typename F>
double median_cpu_ms(int runs, F&& f) {
  std::vector<double> ms;
  for (int i = 0; i < runs; ++i) {
    const double t0 = thread_cpu_ms();
    f(i);
    ms.push_back(thread_cpu_ms() - t0);
  }
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

// The q-quantile (0..1) of the samples, the nearest rank below.
inline double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
}

}  // namespace scooter::bench
