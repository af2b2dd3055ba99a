// Planning off the loop (DESIGN.md section 3): an ordinary thread owns a Planner; the loop
// posts a request (newest wins) and later picks up the result, neither ever blocking, over
// lock-free triple buffers (rt/triple_buffer.hpp, header-only).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <thread>

#include "planning/planner.hpp"
#include "rt/triple_buffer.hpp"

namespace scooter::planning {

struct PlanRequest {
  uint64_t id = 0;
  Pose2 start;
  Goal goal;
};

class PlannerWorker {
 public:
  // Starts the thread. The grid is shared with whoever else reads it (it is immutable).
  PlannerWorker(std::shared_ptr<const GridMap> grid, const PlannerParams& params);
  ~PlannerWorker();  // finishes the plan under way (bounded by its limits) and joins
  PlannerWorker(const PlannerWorker&) = delete;
  PlannerWorker& operator=(const PlannerWorker&) = delete;

  // Loop side. Non-blocking and allocation-free. Returns the request's id (1, 2, ...);
  // a request not yet started is replaced by a newer one.
  uint64_t post(const Pose2& start, const Goal& goal);
  // The newest finished result not taken yet: true and *out / *id filled. Copying into
  // `out` allocates nothing when out.path has room for max_segments (Path::reserve).
  bool try_take(PlanResult& out, uint64_t* id = nullptr);
  // Requests posted and not yet answered.
  bool busy() const {
    return answered_.load(std::memory_order_acquire) < posted_.load(std::memory_order_acquire);
  }

 private:
  struct Answer {
    uint64_t id = 0;
    PlanResult result;
  };
  void run();

  std::shared_ptr<const GridMap> grid_;
  Planner planner_;
  rt::TripleBuffer<PlanRequest> requests_;
  rt::TripleBuffer<Answer> answers_;
  std::atomic<uint64_t> posted_{0};    // written by the loop; the worker waits on it
  std::atomic<uint64_t> answered_{0};  // id of the last answer published
  std::atomic<bool> stop_{false};
  uint64_t next_id_ = 0;  // loop side
  std::thread thread_;
};

}  // namespace scooter::planning
