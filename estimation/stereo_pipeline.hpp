// The stereo stage as the loop runs it: check the pair, convert colour to grey, rectify
// (or skip for an already rectified source), match edge points, extract object points and
// build the range profile into a StereoObservation. Buffers are allocated at construction.
#pragma once

#include <cstdint>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>

#include "estimation/edge_stereo.hpp"
#include "estimation/object_points.hpp"
#include "estimation/observation.hpp"
#include "estimation/range_profile.hpp"
#include "estimation/rectification.hpp"
#include "estimation/stereo_params.hpp"

namespace scooter::estimation {

enum class StereoStatus : uint8_t {
  kOk,
  kEmptyImage,           // an image has no pixels
  kSizeMismatch,         // left and right differ in size
  kWrongSize,            // not the configured camera size
  kUnsupportedDepth,     // not 8 bits per channel
  kUnsupportedChannels,  // neither grey (1), BGR (3) nor BGRA (4)
};

const char* to_string(StereoStatus status);

// Why a pair cannot be processed, with the sizes and types involved; empty when it can.
// For start-up, tools and logs (allocates); the loop uses the StereoStatus.
std::string describe_pair_problem(const cv::Mat& left, const cv::Mat& right,
                                  const CameraModel& camera);

class StereoPipeline {
 public:
  // Already rectified source (the simulator): params.camera is the rectified model.
  explicit StereoPipeline(const StereoParams& params);
  // Raw cameras: the camera model comes from the calibration's rectification (params.camera
  // is replaced by it; image size from params.camera.width/height).
  StereoPipeline(const StereoParams& params, const StereoCalibration& calibration);

  // Reserves `out`'s vectors for this pipeline (start-up).
  void prepare(StereoObservation& out) const;

  // Processes one pair; on anything but kOk `out` is left empty (no points, profile at max
  // range). Never throws; does not allocate once prepare() was called on `out`, except
  // inside cv::remap when rectifying raw cameras (see Rectifier::apply).
  StereoStatus process(const cv::Mat& left, const cv::Mat& right, double pan_rad,
                       int64_t timestamp_ns, StereoObservation& out);

  const StereoParams& params() const { return params_; }
  const EdgeStereoMatcher& matcher() const { return matcher_; }
  const ObjectPointExtractor& extractor() const { return extractor_; }
  const RangeProfileBuilder& profile_builder() const { return profile_; }
  // The rectified grey images of the last pair (for tools and overlays).
  const cv::Mat& left_grey() const { return *left_used_; }
  const cv::Mat& right_grey() const { return *right_used_; }

 private:
  static StereoParams rectified(StereoParams params, const StereoCalibration& calibration);
  // Grey input is used in place; BGR/BGRA is converted into the preallocated `grey`.
  void to_grey(const cv::Mat& in, cv::Mat& grey, const cv::Mat*& used) const;

  StereoParams params_;
  std::unique_ptr<Rectifier> rectifier_;
  EdgeStereoMatcher matcher_;
  ObjectPointExtractor extractor_;
  RangeProfileBuilder profile_;
  cv::Mat left_grey_, right_grey_, left_rect_, right_rect_;
  const cv::Mat* left_used_ = &left_grey_;
  const cv::Mat* right_used_ = &right_grey_;
};

}  // namespace scooter::estimation
