// The allocation guard itself: it sees every form of operator new on the calling thread,
// not other threads', and ExpectNoAllocations fails a test that allocates.
#include "tests/support/alloc_guard.hpp"

#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>

#include <memory>
#include <new>
#include <string>
#include <thread>
#include <vector>

namespace scooter::test {
namespace {

// Keeps the compiler from eliding a new/delete pair.
template <typename T>
void escape(T* p) {
  asm volatile("" : : "g"(p) : "memory");
}

TEST(AllocGuard, CountsEveryFormOfNew) {
  AllocationScope scope;
  int* one = new int(1);
  escape(one);
  delete one;
  EXPECT_EQ(scope.count(), 1u);
  EXPECT_EQ(scope.bytes(), sizeof(int));

  int* many = new int[10];
  escape(many);
  delete[] many;
  int* quiet = new (std::nothrow) int(2);
  escape(quiet);
  delete quiet;
  struct alignas(128) Wide {
    char bytes[128];
  };
  auto* wide = new Wide;
  escape(wide);
  EXPECT_EQ(reinterpret_cast<uintptr_t>(wide) % 128, 0u);
  delete wide;
  auto* wide_array = new Wide[2];
  escape(wide_array);
  delete[] wide_array;
  EXPECT_EQ(scope.count(), 5u);
}

TEST(AllocGuard, CountsContainersAndStrings) {
  AllocationScope scope;
  std::vector<int> v;
  v.push_back(1);
  std::string s(100, 'x');
  escape(&s);
  auto p = std::make_shared<int>(3);
  EXPECT_EQ(scope.count(), 3u);
}

TEST(AllocGuard, OtherThreadsDoNotCountOnThisOne) {
  std::thread worker;
  const uint64_t total_before = AllocCounter::total_count();
  uint64_t worker_count = 0;
  worker = std::thread([&] {
    AllocationScope mine;
    std::vector<int> v(100);
    escape(v.data());
    worker_count = mine.count();
  });
  const uint64_t after_spawn = AllocCounter::thread_count();  // std::thread allocates its state
  worker.join();
  EXPECT_EQ(worker_count, 1u);
  EXPECT_EQ(AllocCounter::thread_count(), after_spawn);
  EXPECT_GE(AllocCounter::total_count() - total_before, 2u);
}

void allocate_inside_a_guard() {
  ExpectNoAllocations guard("the guarded block");
  int* p = new int(4);
  escape(p);
  delete p;
}

TEST(AllocGuard, ExpectNoAllocationsFailsWhenTheBlockAllocates) {
  EXPECT_NONFATAL_FAILURE(allocate_inside_a_guard(),
                          "the guarded block: 1 heap allocation(s), 4 bytes");
}

TEST(AllocGuard, ExpectNoAllocationsPassesAnAllocationFreeBlock) {
  int x = 0;
  {
    ExpectNoAllocations guard("arithmetic");
    for (int i = 0; i < 100; ++i) x += i;
  }
  EXPECT_EQ(x, 4950);
}

}  // namespace
}  // namespace scooter::test
