// What every fuzz target uses to state an invariant: FUZZ_CHECK(cond, what) prints the
// failed condition with its file and line and aborts, which libFuzzer reports as a crash
// (and saves the input as a reproducer) and the corpus replay reports as a failed test.
#pragma once

#include <cstdarg>
#include <cstdio>
#include <cstdlib>

namespace scooter::fuzz {

[[noreturn]] inline void invariant_failed(const char* file, int line, const char* condition,
                                          const char* what) {
  std::fprintf(stderr, "%s:%d: fuzz invariant failed: %s (%s)\n", file, line, condition, what);
  std::abort();
}

// With SCOOTER_FUZZ_VERBOSE set, a target says what it made of an input ("loaded", "refused:
// ..."), which is what one wants to know when replaying a seed or a reproducer by hand.
inline bool verbose() {
  static const bool on = std::getenv("SCOOTER_FUZZ_VERBOSE") != nullptr;
  return on;
}

[[gnu::format(printf, 1, 2)]] inline void note(const char* format, ...) {
  if (!verbose()) return;
  va_list args;
  va_start(args, format);
  std::vfprintf(stderr, format, args);
  va_end(args);
  std::fputc('\n', stderr);
}

}  // namespace scooter::fuzz

#define FUZZ_CHECK(condition, what)                                            \
  do {                                                                         \
    if (!(condition)) {                                                        \
      ::scooter::fuzz::invariant_failed(__FILE__, __LINE__, #condition, what); \
    }                                                                          \
  } while (false)
