// The planning thread: wait for a request (atomic wait, no lock), plan, publish.
#include "planning/planner_worker.hpp"

#include <utility>

namespace scooter::planning {

PlannerWorker::PlannerWorker(std::shared_ptr<const GridMap> grid, const PlannerParams& params)
    : grid_(std::move(grid)), planner_(*grid_, params) {
  thread_ = std::thread([this] { run(); });
}

PlannerWorker::~PlannerWorker() {
  stop_.store(true, std::memory_order_release);
  // Wake the waiter: wait() returns when the value differs, so bump a value it watches.
  posted_.fetch_add(uint64_t{1} << 63, std::memory_order_acq_rel);
  posted_.notify_all();
  if (thread_.joinable()) thread_.join();
}

uint64_t PlannerWorker::post(const Pose2& start, const Goal& goal) {
  const uint64_t id = ++next_id_;
  PlanRequest& slot = requests_.write_buffer();
  slot.id = id;
  slot.start = start;
  slot.goal = goal;
  requests_.publish();
  posted_.store(id, std::memory_order_release);
  posted_.notify_one();
  return id;
}

bool PlannerWorker::try_take(PlanResult& out, uint64_t* id) {
  if (!answers_.update()) return false;
  const Answer& a = answers_.read();
  out = a.result;
  if (id != nullptr) *id = a.id;
  return true;
}

void PlannerWorker::run() {
  uint64_t seen = 0;
  for (;;) {
    posted_.wait(seen, std::memory_order_acquire);
    if (stop_.load(std::memory_order_acquire)) return;
    seen = posted_.load(std::memory_order_acquire);
    PlanRequest request;
    if (!requests_.try_read(request)) continue;  // already answered the newest
    Answer& slot = answers_.write_buffer();
    slot.id = request.id;
    slot.result = planner_.plan(request.start, request.goal);
    answers_.publish();
    answered_.store(request.id, std::memory_order_release);
  }
}

}  // namespace scooter::planning
