// Global relocalization from the appearance-based visual map (issue 10 item 7; Sim and Dudek
// 2001, sections V-VI): during TEACH the loop keeps left images with their estimated poses in
// preallocated slots; at the teach run's end a worker thread trains the visual map from them.
// On request, with a loaded visual map, the loop sweeps the pan head and hands each image to
// the worker, which localizes it and keeps the one of least consistency measure M
// (001 VI-A: its pan turns the camera to the map's training heading); the result (front-wheel
// pose and covariance) goes back to the loop. Loop and worker talk only through atomics and
// the slots they hand over (no locks, no allocation on the loop's side); the maps themselves
// are exchanged with the control server's thread under a mutex the loop never takes.
#pragma once

#include <Eigen/Core>
#include <array>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <opencv2/core/mat.hpp>
#include <string>
#include <thread>
#include <vector>

#include "estimation/pose.hpp"
#include "estimation/visual_map.hpp"
#include "estimation/visual_map_file.hpp"

namespace scooter::app {

// The visual_map.* keys of the daemon (daemon_options.cpp, visual_map_options()).
struct VisualMapOptions {
  estimation::VisualMapParams params;
  int width_px = 640, height_px = 480;  // the left camera's images
  double teach_spacing_m = 0.15;        // one image per this much travel
  int teach_images = 64;                // slots (0: no visual map from a teach run)
  // Images are kept only while the camera's world heading (robot heading + pan) is within
  // this of the run's first kept image: the map is trained at one heading (001 VII).
  double teach_heading_tolerance_rad = 3.0 * 0.017453292519943295;
  int min_training_images = 10;
  double sweep_step_rad = 5.0 * 0.017453292519943295;  // pan step of the relocalize sweep
  double sweep_settle_rad = 0.5 * 0.017453292519943295;
  double pan_min_rad = -1.5707963267948966, pan_max_rad = 1.5707963267948966;
  Eigen::Vector2d head_offset_m = Eigen::Vector2d::Zero();  // pan axis from the front wheel
  double trust_sigma_m = 0.3;  // largest position standard deviation trusted
  // A map loaded with its visual map while the pose is unknown is relocalized at once.
  bool relocalize_at_start = true;
};

// What a relocalization said (status, events). Plain values: it crosses the loop's status.
struct Relocalization {
  enum class State : uint8_t {
    kNone,
    kSweeping,
    kEstimating,
    kTrusted,
    kUncertain,
    kFailed,
    kCancelled
  };
  State state = State::kNone;
  uint64_t count = 0;             // relocalizations finished since start
  estimation::PoseEstimate pose;  // front wheel; valid in kTrusted and kUncertain
  double sigma_m = 0.0;           // largest position standard deviation
  double heading_sigma_rad = 0.0;
  double pan_rad = 0.0;      // of the image chosen
  double consistency = 0.0;  // its M (Eq. 7-8)
  int images = 0;            // of the sweep
  int inliers = 0;
};
std::string_view to_string(Relocalization::State state);
// The operator's message for a state: "relocalization uncertain: ask the operator", ...
std::string_view relocalization_message(Relocalization::State state);

class VisualRelocalizer {
 public:
  explicit VisualRelocalizer(const VisualMapOptions& options);  // allocates the slots
  ~VisualRelocalizer();  // finishes the job under way and joins
  VisualRelocalizer(const VisualRelocalizer&) = delete;
  VisualRelocalizer& operator=(const VisualRelocalizer&) = delete;

  const VisualMapOptions& options() const { return options_; }

  // --- The loop's side: non-blocking, allocation-free. ---
  // A teach run starts: its images replace the last run's (unless a training still reads
  // them: then this run keeps none).
  void teach_begin();
  // Keeps `left` when the run has travelled far enough since the last kept image and the
  // camera looks along the run's training heading. pose: the front wheel's estimate.
  void teach_capture(const cv::Mat& left, const estimation::PoseEstimate& pose, double pan_rad,
                     double travel_m);
  // The run is over: the worker trains from its images (when there are enough).
  void teach_end();
  int teach_kept() const { return teach_count_; }

  // A loaded visual map is installed (relocalize is possible).
  bool has_map() const { return has_map_.load(std::memory_order_acquire); }
  // Starts a sweep; false when a relocalization is still under way.
  bool start_sweep();
  // The pans of the sweep, in order.
  int sweep_size() const { return sweep_size_; }
  double sweep_pan(int index) const;
  // One sweep image at its measured pan; false when the worker has no free slot yet (try
  // again in a later cycle).
  bool offer_sweep_image(const cv::Mat& left, double pan_rad);
  // All images are offered: the worker decides.
  void finish_sweep();
  void cancel_sweep();  // leaving IDLE: the answer of this sweep is dropped
  // The worker's answer, once: true and *out filled.
  bool try_take_result(Relocalization& out);
  // Work posted and not yet done (lockstep simulation waits for it, as for the planner).
  bool busy() const;

  // --- Ordinary threads (the control server, map store). ---
  // The map trained from the last teach run (nullptr: none yet, or it failed); waits for a
  // training under way.
  std::shared_ptr<const estimation::StoredVisualMap> trained_map() const;
  std::string training_message() const;  // why the last training gave no map (or its size)
  // The visual map of the loaded map (nullptr: the loaded map has none). tag: the one the
  // map's repeat plan carries (reserve_tag()), so the loop can tell that the visual map
  // installed is the one of the plan it has taken.
  void install(std::shared_ptr<const estimation::StoredVisualMap> map, uint64_t tag = 0);
  uint64_t reserve_tag() { return next_tag_.fetch_add(1, std::memory_order_acq_rel) + 1; }
  // Any thread: the tag of the visual map installed (0: none, or installed without a tag).
  uint64_t installed_tag() const { return installed_tag_.load(std::memory_order_acquire); }

 private:
  struct TeachSlot {
    cv::Mat grey;
    Eigen::Vector2d pan_axis = Eigen::Vector2d::Zero();  // world position of the pan axis
  };
  static constexpr int kSweepSlots = 2;
  struct SweepSlot {
    cv::Mat grey;
    double pan_rad = 0.0;
    std::atomic<int> filled{0};  // 1: the worker's until it sets 0
  };
  void run();
  void train();
  void localize_slot(SweepSlot& slot);
  void decide();
  void wake();

  VisualMapOptions options_;
  // Teach slots: the loop's while teach_state_ is 0, the worker's while it is 1.
  std::vector<TeachSlot> teach_;
  int teach_count_ = 0;
  bool teach_active_ = false;
  double teach_heading_rad_ = 0.0;
  double last_travel_m_ = 0.0;
  std::atomic<int> teach_state_{0};  // 0 loop, 1 training
  // Sweep.
  std::array<SweepSlot, kSweepSlots> sweep_;
  int sweep_size_ = 0;
  int next_slot_ = 0;                    // loop: the slot the next image goes to
  int worker_slot_ = 0;                  // worker: the slot it reads next
  std::atomic<uint64_t> sweep_id_{0};    // bumped by start/cancel
  std::atomic<uint64_t> finish_id_{0};   // = sweep_id_ when the sweep is complete
  std::atomic<uint64_t> decided_id_{0};  // the worker's answer is for this sweep
  std::atomic<uint64_t> taken_id_{0};    // loop: the answer taken
  std::atomic<uint64_t> seen_sweep_{0};  // worker: the sweep it has set up
  std::atomic<int> offered_{0}, localized_{0};
  Relocalization result_;  // written by the worker before decided_id_
  // The worker's best image of the sweep so far.
  std::shared_ptr<const estimation::StoredVisualMap> sweep_map_;
  std::unique_ptr<estimation::VisualMap> sweep_visual_;
  const estimation::StoredVisualMap* sweep_visual_of_ = nullptr;
  bool best_valid_ = false;
  estimation::PositionEstimate best_;
  double best_m_ = 0.0, best_pan_ = 0.0;
  int best_inliers_ = 0, sweep_images_ = 0;
  uint64_t worker_sweep_ = 0;
  uint64_t results_ = 0;
  // Maps (ordinary threads and the worker).
  mutable std::mutex mutex_;
  mutable std::condition_variable trained_cv_;
  bool training_ = false;
  std::shared_ptr<const estimation::StoredVisualMap> trained_;
  std::string training_message_ = "no teach run yet";
  std::shared_ptr<const estimation::StoredVisualMap> installed_;
  std::atomic<bool> has_map_{false};
  std::atomic<uint64_t> installed_tag_{0};
  std::atomic<uint64_t> next_tag_{0};
  // Worker wake-up.
  std::atomic<uint64_t> work_{0};
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace scooter::app
