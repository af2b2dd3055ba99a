// Allocation guard for tests: the binary that links scooter_alloc_guard has every form of
// operator new/delete replaced by one that counts heap allocations per thread, so a test
// can check that the loop, after warm-up, allocates nothing (DESIGN.md section 3).
// malloc() itself is not replaced: C++ containers, strings, std::function and fmt/spdlog
// all allocate through operator new; direct malloc calls are not seen.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <source_location>

namespace scooter::test {

class AllocCounter {
 public:
  // Allocations (calls of any operator new) and bytes asked for by the calling thread.
  static uint64_t thread_count();
  static uint64_t thread_bytes();
  // Allocations by all threads.
  static uint64_t total_count();
  // While armed, the calling thread's next allocation prints its size and aborts (run
  // the test in gdb to see who allocated). Arming does not allocate.
  static void set_abort_on_allocation(bool armed);
};

// Counts the calling thread's allocations from construction on.
class AllocationScope {
 public:
  AllocationScope()
      : count0_(AllocCounter::thread_count()), bytes0_(AllocCounter::thread_bytes()) {}
  uint64_t count() const { return AllocCounter::thread_count() - count0_; }
  uint64_t bytes() const { return AllocCounter::thread_bytes() - bytes0_; }

 private:
  uint64_t count0_;
  uint64_t bytes0_;
};

// A gtest failure, at the place it was declared, when the calling thread allocated
// during its lifetime:  { ExpectNoAllocations guard("one cycle"); executive.run_once(); }
class ExpectNoAllocations {
 public:
  explicit ExpectNoAllocations(const char* what,
                               std::source_location where = std::source_location::current())
      : what_(what), where_(where) {}
  ~ExpectNoAllocations() {
    const uint64_t count = scope_.count();
    const uint64_t bytes = scope_.bytes();
    if (count != 0) {
      ADD_FAILURE_AT(where_.file_name(), static_cast<int>(where_.line()))
          << what_ << ": " << count << " heap allocation(s), " << bytes
          << " bytes, where none were expected";
    }
  }
  ExpectNoAllocations(const ExpectNoAllocations&) = delete;
  ExpectNoAllocations& operator=(const ExpectNoAllocations&) = delete;

 private:
  const char* what_;
  std::source_location where_;
  AllocationScope scope_;
};

}  // namespace scooter::test
