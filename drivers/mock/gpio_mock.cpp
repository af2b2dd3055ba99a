// The mock GPIO backend and its panel: a lock-free block of input edges, input levels and
// output levels, owned in process or mapped from /dev/shm.
#include "drivers/mock/gpio_mock.hpp"

#include <algorithm>
#include <ctime>
#include <stdexcept>

#include "drivers/mock/shm_object.hpp"

namespace scooter::drivers::mock {
namespace {

constexpr mode_t kMode = 0660;

uint64_t pack(bool active, int64_t t_ns) {
  return (static_cast<uint64_t>(t_ns < 0 ? 0 : t_ns) << 1) | (active ? 1U : 0U);
}
bool packed_active(uint64_t word) {
  return (word & 1U) != 0;
}
int64_t packed_time(uint64_t word) {
  return static_cast<int64_t>(word >> 1);
}

int64_t monotonic_ns() {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

size_t at(GpioLine line) {
  return static_cast<size_t>(index_of(line));
}

}  // namespace

class MockGpioStore {
 public:
  MockGpioStore() : heap_(std::make_unique<MockGpioBlock>()), block_(heap_.get()) {
    block_->magic.store(MockGpioBlock::kMagic);
  }
  explicit MockGpioStore(const std::string& name)
      : object_(shm_object_name("gpio", name)),
        mapping_(ShmMapping::open_or_create(object_, sizeof(MockGpioBlock), kMode)),
        block_(static_cast<MockGpioBlock*>(mapping_.data())) {
    uint64_t expected = 0;
    if (!block_->magic.compare_exchange_strong(expected, MockGpioBlock::kMagic) &&
        expected != MockGpioBlock::kMagic) {
      throw std::runtime_error("mock GPIO " + object_ + ": bad header (magic " +
                               std::to_string(expected) + ", expected " +
                               std::to_string(MockGpioBlock::kMagic) +
                               "): not a scooterd mock GPIO block; remove /dev/shm" + object_);
    }
  }
  MockGpioBlock& block() { return *block_; }

 private:
  std::unique_ptr<MockGpioBlock> heap_;
  std::string object_;
  ShmMapping mapping_;
  MockGpioBlock* block_;
};

MockGpioPanel::MockGpioPanel(std::shared_ptr<MockGpioStore> store) : store_(std::move(store)) {}

MockGpioPanel MockGpioPanel::attach(const std::string& name) {
  return MockGpioPanel(std::make_shared<MockGpioStore>(name));
}

void MockGpioPanel::set_input(GpioLine line, bool active, int64_t t_ns) {
  if (!is_input(line))
    throw std::invalid_argument(std::string("mock GPIO: ") + to_string(line) +
                                " is an output, expected estop or teach_button");
  MockGpioBlock::Input& input = store_->block().inputs[at(line)];
  const uint64_t word = pack(active, t_ns);
  const uint64_t head = input.head.load(std::memory_order_relaxed);
  if (head - input.tail.load(std::memory_order_acquire) < MockGpioBlock::kEdgeCapacity) {
    input.edges[head % MockGpioBlock::kEdgeCapacity].store(word, std::memory_order_relaxed);
    input.head.store(head + 1, std::memory_order_release);
  } else {
    input.overflows.fetch_add(1, std::memory_order_relaxed);
  }
  input.level.store(word, std::memory_order_release);
}

void MockGpioPanel::set_input(GpioLine line, bool active) {
  set_input(line, active, monotonic_ns());
}

bool MockGpioPanel::input(GpioLine line) const {
  return packed_active(store_->block().inputs[at(line)].level.load(std::memory_order_acquire));
}

bool MockGpioPanel::output(GpioLine line) const {
  return store_->block().outputs[at(line)].active.load(std::memory_order_acquire) != 0;
}

uint64_t MockGpioPanel::output_changes(GpioLine line) const {
  return store_->block().outputs[at(line)].changes.load(std::memory_order_acquire);
}

uint64_t MockGpioPanel::overflows(GpioLine line) const {
  return store_->block().inputs[at(line)].overflows.load(std::memory_order_relaxed);
}

MockGpioLines::MockGpioLines(const GpioOptions& options, int64_t now_ns)
    : store_(std::make_shared<MockGpioStore>()) {
  init(options, now_ns);
}

MockGpioLines::MockGpioLines(const GpioOptions& options, const std::string& shm_name,
                             int64_t now_ns)
    : store_(std::make_shared<MockGpioStore>(shm_name)) {
  init(options, now_ns);
}

MockGpioLines::~MockGpioLines() {
  for (int i = 0; i < kGpioLineCount; ++i) set(static_cast<GpioLine>(i), false);  // leave safe
}

void MockGpioLines::init(const GpioOptions& options, int64_t now_ns) {
  MockGpioBlock& block = store_->block();
  for (int i = 0; i < kGpioLineCount; ++i) {
    const auto line = static_cast<GpioLine>(i);
    configured_[static_cast<size_t>(i)] =
        parse_gpio_line_spec(line, options.lines[static_cast<size_t>(i)]).configured;
    if (is_input(line)) {
      // Edges pushed before we started are history: begin at the current level.
      MockGpioBlock::Input& input = block.inputs[static_cast<size_t>(i)];
      input.tail.store(input.head.load(std::memory_order_acquire), std::memory_order_release);
      debouncers_[static_cast<size_t>(i)] = Debouncer(
          options.debounce_ns, packed_active(input.level.load(std::memory_order_acquire)), now_ns);
    } else {
      MockGpioBlock::Output& output = block.outputs[static_cast<size_t>(i)];
      if (output.active.exchange(0, std::memory_order_acq_rel) != 0) {
        output.changes.fetch_add(1, std::memory_order_acq_rel);  // safe initial value
      }
    }
  }
}

size_t MockGpioLines::poll_events(std::span<GpioEvent> out, int64_t now_ns) {
  MockGpioBlock& block = store_->block();
  for (GpioLine line : {GpioLine::kEstop, GpioLine::kTeachButton}) {
    if (!configured_[at(line)]) continue;
    MockGpioBlock::Input& input = block.inputs[at(line)];
    Debouncer& debouncer = debouncers_[at(line)];
    const auto emit = [&](const std::optional<SettledLevel>& settled) {
      if (settled) queue_.push(GpioEvent{line, settled->active, settled->since_ns});
    };
    const uint64_t head = input.head.load(std::memory_order_acquire);
    uint64_t tail = input.tail.load(std::memory_order_relaxed);
    for (; tail != head; ++tail) {
      const uint64_t word =
          input.edges[tail % MockGpioBlock::kEdgeCapacity].load(std::memory_order_relaxed);
      emit(debouncer.feed(packed_active(word), std::min(packed_time(word), now_ns)));
    }
    input.tail.store(tail, std::memory_order_release);
    // As with the kernel's queue: an edge lost to a full queue leaves the level to repair it.
    const uint64_t level = input.level.load(std::memory_order_acquire);
    if (input.head.load(std::memory_order_acquire) == head &&
        packed_active(level) != debouncer.raw()) {
      ++resyncs_;
      emit(debouncer.feed(packed_active(level), std::min(packed_time(level), now_ns)));
    }
    emit(debouncer.settle(now_ns));
  }
  return queue_.pop(out);
}

bool MockGpioLines::active(GpioLine line) const {
  return is_input(line) && configured_[at(line)] && debouncers_[at(line)].level();
}

void MockGpioLines::set(GpioLine line, bool active) {
  if (is_input(line) || !configured_[at(line)]) return;
  MockGpioBlock::Output& output = store_->block().outputs[at(line)];
  if (output.active.exchange(active ? 1 : 0, std::memory_order_acq_rel) != (active ? 1U : 0U)) {
    output.changes.fetch_add(1, std::memory_order_acq_rel);
  }
}

bool MockGpioLines::has(GpioLine line) const {
  return configured_[at(line)];
}

void MockGpioLines::remove_shared(const std::string& name) {
  ShmMapping::unlink(shm_object_name("gpio", name));
}

}  // namespace scooter::drivers::mock
