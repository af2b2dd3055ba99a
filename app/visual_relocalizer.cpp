// Teach images, the training worker and the relocalize sweep (see visual_relocalizer.hpp).
#include "app/visual_relocalizer.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "app/pose_trust.hpp"

namespace scooter::app {
namespace {

Eigen::Matrix2d rotation(double a) {
  Eigen::Matrix2d r;
  r << std::cos(a), -std::sin(a), std::sin(a), std::cos(a);
  return r;
}

}  // namespace

std::string_view to_string(Relocalization::State state) {
  using S = Relocalization::State;
  switch (state) {
    case S::kNone:
      return "none";
    case S::kSweeping:
      return "sweeping";
    case S::kEstimating:
      return "estimating";
    case S::kTrusted:
      return "trusted";
    case S::kUncertain:
      return "uncertain";
    case S::kFailed:
      return "failed";
    case S::kCancelled:
      return "cancelled";
  }
  return "unknown";
}

std::string_view relocalization_message(Relocalization::State state) {
  using S = Relocalization::State;
  switch (state) {
    case S::kNone:
      return "no relocalization yet";
    case S::kSweeping:
      return "relocalizing: sweeping the pan head";
    case S::kEstimating:
      return "relocalizing: estimating the pose";
    case S::kTrusted:
      return "relocalized: pose set from the visual map";
    case S::kUncertain:
      return "relocalization uncertain: ask the operator (pose left unchanged)";
    case S::kFailed:
      return "relocalization failed: no landmark recognized; ask the operator (pose left "
             "unchanged)";
    case S::kCancelled:
      return "relocalization cancelled: the daemon left IDLE (pose left unchanged)";
  }
  return "unknown";
}

VisualRelocalizer::VisualRelocalizer(const VisualMapOptions& options) : options_(options) {
  // As the visual_map.* keys set it (daemon_options.cpp): the patch and its search stay inside
  // the image (options built by hand keep VisualMapParams' own border).
  estimation::VisualMapParams& p = options_.params;
  p.attention.border_px = std::max(p.attention.border_px, p.patch_px / 2 + p.search_px);
  options_.params.validate();
  if (!(options_.sweep_step_rad > 0.0) || !(options_.pan_max_rad > options_.pan_min_rad)) {
    throw std::invalid_argument(
        "visual_map: the relocalize sweep needs a positive step and head.pan_max_deg above "
        "head.pan_min_deg");
  }
  teach_.resize(static_cast<size_t>(std::max(0, options_.teach_images)));
  for (TeachSlot& s : teach_) s.grey.create(options_.height_px, options_.width_px, CV_8UC1);
  for (SweepSlot& s : sweep_) s.grey.create(options_.height_px, options_.width_px, CV_8UC1);
  sweep_size_ =
      static_cast<int>(std::floor(
          (options_.pan_max_rad - options_.pan_min_rad) / options_.sweep_step_rad + 1e-9)) +
      1;
  thread_ = std::thread([this] { run(); });
}

VisualRelocalizer::~VisualRelocalizer() {
  stop_.store(true, std::memory_order_release);
  wake();
  if (thread_.joinable()) thread_.join();
}

void VisualRelocalizer::wake() {
  work_.fetch_add(1, std::memory_order_acq_rel);
  work_.notify_one();
}

void VisualRelocalizer::teach_begin() {
  teach_active_ = teach_state_.load(std::memory_order_acquire) == 0 && !teach_.empty();
  teach_count_ = 0;
}

void VisualRelocalizer::teach_capture(const cv::Mat& left, const estimation::PoseEstimate& pose,
                                      double pan_rad, double travel_m) {
  if (!teach_active_ || teach_count_ >= static_cast<int>(teach_.size())) return;
  if (teach_count_ > 0 && travel_m - last_travel_m_ < options_.teach_spacing_m) return;
  if (left.type() != CV_8UC1 || left.cols != options_.width_px || left.rows != options_.height_px)
    return;
  const double theta = pose.mean(2);
  const double heading = estimation::wrap_angle(theta + pan_rad);
  if (teach_count_ == 0) {
    teach_heading_rad_ = heading;
  } else if (std::abs(estimation::wrap_angle(heading - teach_heading_rad_)) >
             options_.teach_heading_tolerance_rad) {
    return;
  }
  TeachSlot& slot = teach_[static_cast<size_t>(teach_count_)];
  left.copyTo(slot.grey);  // same size and type: no allocation
  slot.pan_axis = pose.mean.head<2>() + rotation(theta) * options_.head_offset_m;
  ++teach_count_;
  last_travel_m_ = travel_m;
}

void VisualRelocalizer::teach_end() {
  if (!teach_active_) return;
  teach_active_ = false;
  teach_state_.store(1, std::memory_order_release);  // the worker's now
  wake();
}

double VisualRelocalizer::sweep_pan(int index) const {
  return options_.pan_min_rad + index * options_.sweep_step_rad;
}

bool VisualRelocalizer::start_sweep() {
  if (busy()) return false;
  for (const SweepSlot& s : sweep_) {
    if (s.filled.load(std::memory_order_acquire) != 0) return false;
  }
  next_slot_ = 0;
  offered_.store(0, std::memory_order_release);
  sweep_id_.fetch_add(1, std::memory_order_acq_rel);
  wake();
  return true;
}

bool VisualRelocalizer::offer_sweep_image(const cv::Mat& left, double pan_rad) {
  // Not before the worker has set the sweep up (it clears the slots then).
  if (seen_sweep_.load(std::memory_order_acquire) != sweep_id_.load(std::memory_order_acquire))
    return false;
  SweepSlot& slot = sweep_[static_cast<size_t>(next_slot_)];
  if (slot.filled.load(std::memory_order_acquire) != 0) return false;
  if (left.type() != CV_8UC1 || left.cols != options_.width_px || left.rows != options_.height_px)
    return false;
  left.copyTo(slot.grey);
  slot.pan_rad = pan_rad;
  slot.filled.store(1, std::memory_order_release);
  next_slot_ = (next_slot_ + 1) % kSweepSlots;
  offered_.fetch_add(1, std::memory_order_acq_rel);
  wake();
  return true;
}

void VisualRelocalizer::finish_sweep() {
  finish_id_.store(sweep_id_.load(std::memory_order_acquire), std::memory_order_release);
  wake();
}

void VisualRelocalizer::cancel_sweep() {
  sweep_id_.fetch_add(1, std::memory_order_acq_rel);
  wake();
}

bool VisualRelocalizer::try_take_result(Relocalization& out) {
  const uint64_t decided = decided_id_.load(std::memory_order_acquire);
  if (decided == 0 || decided != sweep_id_.load(std::memory_order_acquire) ||
      decided == taken_id_.load(std::memory_order_acquire)) {
    return false;
  }
  out = result_;
  taken_id_.store(decided, std::memory_order_release);
  return true;
}

bool VisualRelocalizer::busy() const {
  if (teach_state_.load(std::memory_order_acquire) != 0) return true;
  for (const SweepSlot& s : sweep_) {
    if (s.filled.load(std::memory_order_acquire) != 0) return true;
  }
  const uint64_t finished = finish_id_.load(std::memory_order_acquire);
  if (finished > decided_id_.load(std::memory_order_acquire)) return true;
  // A sweep started that the worker has not set up yet (it builds the map's scratch).
  return sweep_id_.load(std::memory_order_acquire) != seen_sweep_.load(std::memory_order_acquire);
}

std::shared_ptr<const estimation::StoredVisualMap> VisualRelocalizer::trained_map() const {
  std::unique_lock lock(mutex_);
  trained_cv_.wait(lock, [&] { return teach_state_.load(std::memory_order_acquire) == 0; });
  return trained_;
}

std::string VisualRelocalizer::training_message() const {
  std::lock_guard lock(mutex_);
  return training_message_;
}

void VisualRelocalizer::install(std::shared_ptr<const estimation::StoredVisualMap> map,
                                uint64_t tag) {
  std::lock_guard lock(mutex_);
  installed_ = std::move(map);
  has_map_.store(installed_ != nullptr, std::memory_order_release);
  installed_tag_.store(installed_ != nullptr ? tag : 0, std::memory_order_release);
}

void VisualRelocalizer::run() {
  uint64_t seen = 0;
  for (;;) {
    work_.wait(seen, std::memory_order_acquire);
    seen = work_.load(std::memory_order_acquire);
    if (stop_.load(std::memory_order_acquire)) return;
    if (teach_state_.load(std::memory_order_acquire) == 1) train();
    const uint64_t id = sweep_id_.load(std::memory_order_acquire);
    if (id != worker_sweep_) {
      // A new sweep (or a cancelled one): what is still in the slots belongs to the old one.
      for (SweepSlot& s : sweep_) s.filled.store(0, std::memory_order_release);
      worker_sweep_ = id;
      worker_slot_ = 0;
      best_valid_ = false;
      sweep_images_ = 0;
      {
        std::lock_guard lock(mutex_);
        sweep_map_ = installed_;
      }
      if (sweep_map_ && sweep_map_.get() != sweep_visual_of_) {
        try {
          sweep_visual_ = std::make_unique<estimation::VisualMap>(sweep_map_->model);
          sweep_visual_of_ = sweep_map_.get();
        } catch (const std::exception& e) {
          spdlog::error("relocalize: the loaded visual map cannot be used: {}", e.what());
          sweep_visual_.reset();
          sweep_visual_of_ = nullptr;
        }
      }
      seen_sweep_.store(id, std::memory_order_release);
      // An image may have come in with the new id already: look again at once.
      work_.fetch_add(1, std::memory_order_acq_rel);
      seen = work_.load(std::memory_order_acquire) - 1;
      continue;
    }
    SweepSlot* slot = &sweep_[static_cast<size_t>(worker_slot_)];
    while (slot->filled.load(std::memory_order_acquire) != 0) {
      localize_slot(*slot);
      slot->filled.store(0, std::memory_order_release);
      worker_slot_ = (worker_slot_ + 1) % kSweepSlots;
      slot = &sweep_[static_cast<size_t>(worker_slot_)];
    }
    if (finish_id_.load(std::memory_order_acquire) == worker_sweep_ &&
        decided_id_.load(std::memory_order_acquire) != worker_sweep_ &&
        sweep_images_ == offered_.load(std::memory_order_acquire)) {
      decide();
    }
  }
}

void VisualRelocalizer::train() {
  {
    std::lock_guard lock(mutex_);
    trained_.reset();  // a new teach run's map: the last run's visual map does not belong to it
  }
  std::shared_ptr<estimation::StoredVisualMap> stored;
  std::string message;
  if (teach_count_ < options_.min_training_images) {
    message = fmt::format(
        "no visual map: the teach run kept {} images at its training heading, expected at least "
        "{} (visual_map.min_training_images; the camera must look along the first kept image's "
        "heading within visual_map.teach_heading_tolerance_deg)",
        teach_count_, options_.min_training_images);
  } else {
    std::vector<estimation::TrainingImage> images;
    images.reserve(static_cast<size_t>(teach_count_));
    for (int i = 0; i < teach_count_; ++i) {
      images.push_back(
          {teach_[static_cast<size_t>(i)].grey, teach_[static_cast<size_t>(i)].pan_axis});
    }
    try {
      const estimation::VisualMap map(images, options_.params);
      stored = std::make_shared<estimation::StoredVisualMap>();
      stored->model = map.model();
      stored->heading_rad = teach_heading_rad_;
      message = fmt::format("visual map trained from {} teach images: {} landmarks", teach_count_,
                            map.stats().landmarks);
    } catch (const std::exception& e) {
      message =
          fmt::format("no visual map from the teach run's {} images: {}", teach_count_, e.what());
    }
  }
  spdlog::info("{}", message);
  {
    std::lock_guard lock(mutex_);
    trained_ = std::move(stored);
    training_message_ = message;
    teach_state_.store(0, std::memory_order_release);
  }
  trained_cv_.notify_all();
}

void VisualRelocalizer::localize_slot(SweepSlot& slot) {
  ++sweep_images_;
  if (!sweep_visual_) return;
  try {
    const estimation::Localization loc = sweep_visual_->localize(slot.grey);
    if (!loc.estimate || !std::isfinite(loc.consistency)) return;
    // 001 VI-A: the orientation of least M.
    if (!best_valid_ || loc.consistency < best_m_) {
      best_valid_ = true;
      best_ = *loc.estimate;
      best_m_ = loc.consistency;
      best_pan_ = slot.pan_rad;
      best_inliers_ = loc.inliers;
    }
  } catch (const std::exception& e) {
    spdlog::warn("relocalize: an image of the sweep could not be localized: {}", e.what());
  }
}

void VisualRelocalizer::decide() {
  Relocalization r;
  r.images = sweep_images_;
  r.count = ++results_;
  if (!best_valid_ || !sweep_map_) {
    r.state = Relocalization::State::kFailed;
  } else {
    // The pan of least M turned the camera to the training heading h: the body's is h - pan.
    // The map's position is the pan axis; the front wheel is the head offset behind it.
    const double heading = estimation::wrap_angle(sweep_map_->heading_rad - best_pan_);
    const Eigen::Matrix2d rot = rotation(heading);
    Eigen::Matrix2d drot;
    drot << -std::sin(heading), -std::cos(heading), std::cos(heading), -std::sin(heading);
    const Eigen::Vector2d lever = -drot * options_.head_offset_m;  // d wheel / d heading
    // The sweep's step quantizes the heading: half a step as its standard deviation.
    const double sh = 0.5 * options_.sweep_step_rad;
    r.pose.mean << best_.position - rot * options_.head_offset_m, heading;
    r.pose.covariance.setZero();
    r.pose.covariance.topLeftCorner<2, 2>() =
        best_.covariance + sh * sh * lever * lever.transpose();
    r.pose.covariance.block<2, 1>(0, 2) = sh * sh * lever;
    r.pose.covariance.block<1, 2>(2, 0) = sh * sh * lever.transpose();
    r.pose.covariance(2, 2) = sh * sh;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(
        r.pose.covariance.topLeftCorner<2, 2>());
    r.sigma_m = std::sqrt(std::max(0.0, eig.eigenvalues().maxCoeff()));
    r.heading_sigma_rad = sh;
    r.pan_rad = best_pan_;
    r.consistency = best_m_;
    r.inliers = best_inliers_;
    r.state = trust_decision(r.sigma_m, options_.trust_sigma_m);
  }
  result_ = r;
  decided_id_.store(worker_sweep_, std::memory_order_release);
}

}  // namespace scooter::app
