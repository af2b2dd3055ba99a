// Hand-over buffers: semantics on one thread, then two-thread stress tests (run under
// TSan by the concurrency label) that find no torn, lost, duplicated or reordered value.
#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>

#include "rt/clock.hpp"
#include "rt/executive.hpp"
#include "rt/spsc_queue.hpp"
#include "rt/triple_buffer.hpp"

namespace scooter::rt {
namespace {

// A value that is torn when its words disagree.
struct Sample {
  std::array<uint64_t, 8> words{};
  void set(uint64_t v) { words.fill(v); }
  bool consistent() const {
    for (uint64_t w : words) {
      if (w != words[0]) return false;
    }
    return true;
  }
};

TEST(TripleBuffer, ReaderSeesTheNewestPublishedValueOnce) {
  TripleBuffer<int> buffer(-1);
  EXPECT_FALSE(buffer.update());
  EXPECT_EQ(buffer.read(), -1);
  buffer.write(1);
  buffer.write(2);
  EXPECT_TRUE(buffer.update());
  EXPECT_EQ(buffer.read(), 2);  // 1 was overwritten: latest value wins
  EXPECT_FALSE(buffer.update());
  EXPECT_EQ(buffer.read(), 2);
  int out = 0;
  EXPECT_FALSE(buffer.try_read(out));
  EXPECT_EQ(out, 0);
  buffer.write_buffer() = 3;
  buffer.publish();
  EXPECT_TRUE(buffer.try_read(out));
  EXPECT_EQ(out, 3);
}

TEST(SpscQueue, IsFirstInFirstOutAndRefusesWhenFull) {
  SpscQueue<int> queue(3);
  EXPECT_EQ(queue.capacity(), 4u);
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(queue.try_push(i));
  EXPECT_FALSE(queue.try_push(99));
  EXPECT_EQ(queue.size_approx(), 4u);
  int out = -1;
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(queue.try_pop(out));
    EXPECT_EQ(out, i);
  }
  EXPECT_FALSE(queue.try_pop(out));
  EXPECT_EQ(out, 3);
  EXPECT_TRUE(queue.try_push(5));  // the ring wraps
  ASSERT_TRUE(queue.try_pop(out));
  EXPECT_EQ(out, 5);
}

TEST(SpscQueue, MovesValuesThrough) {
  SpscQueue<std::unique_ptr<int>> queue(2);
  EXPECT_TRUE(queue.try_push(std::make_unique<int>(7)));
  std::unique_ptr<int> out;
  ASSERT_TRUE(queue.try_pop(out));
  ASSERT_NE(out, nullptr);
  EXPECT_EQ(*out, 7);
}

TEST(SpscQueue, RejectsAZeroCapacityNamingTheRange) {
  try {
    SpscQueue<int> queue(0);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("capacity must be 1.."), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("got 0"), std::string::npos) << e.what();
  }
}

TEST(TripleBufferStress, ReaderNeverSeesATornOrOlderValue) {
  constexpr uint64_t kValues = 200000;
  TripleBuffer<Sample> buffer;
  std::atomic<bool> done{false};
  std::thread producer([&] {
    for (uint64_t v = 1; v <= kValues; ++v) {
      buffer.write_buffer().set(v);
      buffer.publish();
    }
    done.store(true, std::memory_order_release);
  });
  uint64_t last = 0;
  uint64_t seen = 0;
  bool torn = false;
  bool backwards = false;
  while (true) {
    const bool finished = done.load(std::memory_order_acquire);
    if (buffer.update()) {
      const Sample& s = buffer.read();
      torn |= !s.consistent();
      backwards |= s.words[0] <= last;
      last = s.words[0];
      ++seen;
    }
    if (finished && !buffer.update()) break;
  }
  producer.join();
  EXPECT_FALSE(torn);
  EXPECT_FALSE(backwards);
  EXPECT_GT(seen, 0u);
  // After the producer stopped, the last value it published is what the reader holds.
  EXPECT_EQ(buffer.read().words[0], kValues);
}

TEST(SpscQueueStress, DeliversEveryValueOnceAndInOrder) {
  constexpr uint64_t kValues = 100000;
  SpscQueue<Sample> queue(64);
  uint64_t refused = 0;
  std::thread producer([&] {
    Sample s;
    for (uint64_t v = 1; v <= kValues; ++v) {
      s.set(v);
      while (!queue.try_push(s)) {
        ++refused;
        std::this_thread::yield();
      }
    }
  });
  uint64_t expected = 1;
  bool torn = false;
  bool out_of_order = false;
  Sample s;
  while (expected <= kValues) {
    if (!queue.try_pop(s)) {
      std::this_thread::yield();
      continue;
    }
    torn |= !s.consistent();
    out_of_order |= s.words[0] != expected;
    expected = s.words[0] + 1;
  }
  producer.join();
  EXPECT_FALSE(torn);
  EXPECT_FALSE(out_of_order);
  EXPECT_FALSE(queue.try_pop(s));  // nothing duplicated at the end either
}

TEST(ExecutiveStress, AnotherThreadReadsConsistentStatistics) {
  VirtualClock clock;
  ExecutiveOptions options;
  options.period_ns = 1'000'000;
  options.stats_publish_interval_ns = 0;
  Executive executive(clock, options);
  executive.add_stage({"sense", 500'000}, [&](const Deadline&) { clock.advance(100'000); });
  executive.start();
  std::atomic<bool> done{false};
  std::thread reader([&] {
    ExecutiveStats stats;
    uint64_t last = 0;
    while (!done.load(std::memory_order_acquire)) {
      if (!executive.read_published_stats(stats)) continue;
      // Each snapshot is one cycle's: the stage ran exactly once per cycle.
      EXPECT_EQ(stats.stages[0].runs, stats.cycles);
      EXPECT_GE(stats.cycles, last);
      last = stats.cycles;
    }
  });
  for (int i = 0; i < 20000; ++i) executive.run_once();
  done.store(true, std::memory_order_release);
  reader.join();
  EXPECT_EQ(executive.stats().cycles, 20000u);
}

}  // namespace
}  // namespace scooter::rt
