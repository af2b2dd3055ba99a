// The mock GPIO backend: inputs driven and outputs read by tests, the simulator or (through
// shared memory, backend "mock:NAME") another process such as a HIL test, with the same
// debounce semantics as the gpiod backend. MockGpioPanel is the driving side.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include "drivers/gpio_backend.hpp"
#include "drivers/gpio_debounce.hpp"
#include "drivers/gpio_lines.hpp"

namespace scooter::drivers::mock {

// The state both sides share, in process memory or in /dev/shm/scooter-gpio-NAME. Lock-free:
// each input is a single-producer (the panel) single-consumer (the backend) queue of
// edges like the kernel's event queue (bounded; an edge that finds it full is lost and
// counted) plus the current level, so a lost edge is repaired the way the gpiod backend does.
// Levels and edges are packed as (t_ns << 1) | active in one 64-bit atomic.
struct MockGpioBlock {
  static constexpr uint64_t kMagic = 0x53434f4f47504931ULL;  // "SCOOGPI1"
  static constexpr size_t kEdgeCapacity = 16;

  struct Input {
    std::atomic<uint64_t> level{0};
    std::atomic<uint64_t> head{0};  // edges pushed
    std::atomic<uint64_t> tail{0};  // edges taken
    std::atomic<uint64_t> overflows{0};
    std::array<std::atomic<uint64_t>, kEdgeCapacity> edges{};
  };
  struct Output {
    std::atomic<uint64_t> active{0};
    std::atomic<uint64_t> changes{0};
  };

  std::atomic<uint64_t> magic{0};
  std::array<Input, kGpioLineCount> inputs{};
  std::array<Output, kGpioLineCount> outputs{};
};
static_assert(std::atomic<uint64_t>::is_always_lock_free, "shared atomics must be lock-free");

class MockGpioStore;  // owns the block: heap or shared-memory mapping

// The driving side: sets input levels (logical: true = asserted) and reads outputs.
// One panel per block drives the inputs (single producer).
class MockGpioPanel {
 public:
  explicit MockGpioPanel(std::shared_ptr<MockGpioStore> store);
  // Attaches to (or creates) /dev/shm/scooter-gpio-NAME from another process.
  static MockGpioPanel attach(const std::string& name);

  // The input is at `active` from t_ns on (CLOCK_MONOTONIC or the simulation clock).
  void set_input(GpioLine line, bool active, int64_t t_ns);
  // Same, stamped with CLOCK_MONOTONIC now.
  void set_input(GpioLine line, bool active);
  bool input(GpioLine line) const;
  bool output(GpioLine line) const;
  // Level changes written to the output so far (counts trigger pulses).
  uint64_t output_changes(GpioLine line) const;
  // Edges lost because the backend did not read them in time.
  uint64_t overflows(GpioLine line) const;

 private:
  std::shared_ptr<MockGpioStore> store_;
};

class MockGpioLines final : public GpioLines {
 public:
  // In-process state; panel() drives it.
  MockGpioLines(const GpioOptions& options, int64_t now_ns);
  // Shared state in /dev/shm/scooter-gpio-NAME (created when absent); MockGpioPanel::attach
  // drives it from any process.
  MockGpioLines(const GpioOptions& options, const std::string& shm_name, int64_t now_ns);
  ~MockGpioLines() override;

  size_t poll_events(std::span<GpioEvent> out, int64_t now_ns) override;
  bool active(GpioLine line) const override;
  void set(GpioLine line, bool active) override;
  bool has(GpioLine line) const override;

  MockGpioPanel panel() const { return MockGpioPanel(store_); }
  uint64_t resyncs() const { return resyncs_; }
  uint64_t events_dropped() const { return queue_.dropped(); }

  // Removes /dev/shm/scooter-gpio-NAME (tests, end of a HIL run).
  static void remove_shared(const std::string& name);

 private:
  void init(const GpioOptions& options, int64_t now_ns);

  std::shared_ptr<MockGpioStore> store_;
  std::array<bool, kGpioLineCount> configured_{};
  std::array<Debouncer, kGpioLineCount> debouncers_{};
  GpioEventQueue queue_;
  uint64_t resyncs_ = 0;
};

}  // namespace scooter::drivers::mock
