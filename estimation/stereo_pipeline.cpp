// The stereo stage: input checks, grey conversion, rectification, matching, object points
// and range profile, with every buffer allocated at construction.
#include "estimation/stereo_pipeline.hpp"

#include <opencv2/imgproc.hpp>

namespace scooter::estimation {
namespace {

std::string describe(const cv::Mat& m) {
  return std::to_string(m.cols) + "x" + std::to_string(m.rows) + " " + cv::typeToString(m.type());
}

StereoStatus check_one(const cv::Mat& m, const CameraModel& camera) {
  if (m.empty()) return StereoStatus::kEmptyImage;
  if (m.depth() != CV_8U) return StereoStatus::kUnsupportedDepth;
  if (m.channels() != 1 && m.channels() != 3 && m.channels() != 4) {
    return StereoStatus::kUnsupportedChannels;
  }
  if (m.cols != camera.width || m.rows != camera.height) return StereoStatus::kWrongSize;
  return StereoStatus::kOk;
}

StereoStatus check_pair(const cv::Mat& left, const cv::Mat& right, const CameraModel& camera) {
  if (left.empty() || right.empty()) return StereoStatus::kEmptyImage;
  if (left.size() != right.size()) return StereoStatus::kSizeMismatch;
  const StereoStatus l = check_one(left, camera);
  return l != StereoStatus::kOk ? l : check_one(right, camera);
}

}  // namespace

const char* to_string(StereoStatus status) {
  switch (status) {
    case StereoStatus::kOk:
      return "ok";
    case StereoStatus::kEmptyImage:
      return "empty image";
    case StereoStatus::kSizeMismatch:
      return "left and right images differ in size";
    case StereoStatus::kWrongSize:
      return "image size differs from the configured camera size";
    case StereoStatus::kUnsupportedDepth:
      return "image is not 8 bits per channel";
    case StereoStatus::kUnsupportedChannels:
      return "image is neither grey, BGR nor BGRA";
  }
  return "unknown stereo status";
}

std::string describe_pair_problem(const cv::Mat& left, const cv::Mat& right,
                                  const CameraModel& camera) {
  const StereoStatus status = check_pair(left, right, camera);
  if (status == StereoStatus::kOk) return {};
  std::string which;
  if (status == StereoStatus::kEmptyImage) {
    which = left.empty() && right.empty() ? "both images" : (left.empty() ? "left" : "right");
    return std::string("stereo pair: ") + which + " empty, expected " +
           std::to_string(camera.width) + "x" + std::to_string(camera.height) + " 8-bit images";
  }
  return std::string("stereo pair: ") + to_string(status) + " (left " + describe(left) +
         ", right " + describe(right) + "; expected " + std::to_string(camera.width) + "x" +
         std::to_string(camera.height) + " CV_8UC1, or CV_8UC3/CV_8UC4 converted to grey)";
}

StereoParams StereoPipeline::rectified(StereoParams params, const StereoCalibration& calibration) {
  const Rectifier rectifier(calibration, cv::Size(params.camera.width, params.camera.height));
  params.camera = rectifier.camera();
  return params;
}

StereoPipeline::StereoPipeline(const StereoParams& params)
    : params_(params), matcher_(params), extractor_(params), profile_(params) {
  left_grey_.create(params_.camera.height, params_.camera.width, CV_8UC1);
  right_grey_.create(params_.camera.height, params_.camera.width, CV_8UC1);
}

StereoPipeline::StereoPipeline(const StereoParams& params, const StereoCalibration& calibration)
    : params_(rectified(params, calibration)),
      rectifier_(std::make_unique<Rectifier>(calibration,
                                             cv::Size(params.camera.width, params.camera.height))),
      matcher_(params_),
      extractor_(params_),
      profile_(params_) {
  left_grey_.create(params_.camera.height, params_.camera.width, CV_8UC1);
  right_grey_.create(params_.camera.height, params_.camera.width, CV_8UC1);
  left_rect_.create(params_.camera.height, params_.camera.width, CV_8UC1);
  right_rect_.create(params_.camera.height, params_.camera.width, CV_8UC1);
}

void StereoPipeline::prepare(StereoObservation& out) const {
  out.points.clear();
  out.points.reserve(static_cast<size_t>(params_.camera.width));
  profile_.prepare(out.profile);
}

void StereoPipeline::to_grey(const cv::Mat& in, cv::Mat& grey, const cv::Mat*& used) const {
  if (in.channels() == 1) {
    used = &in;
  } else {
    cv::cvtColor(in, grey, in.channels() == 3 ? cv::COLOR_BGR2GRAY : cv::COLOR_BGRA2GRAY);
    used = &grey;
  }
}

StereoStatus StereoPipeline::process(const cv::Mat& left, const cv::Mat& right, double pan_rad,
                                     int64_t timestamp_ns, StereoObservation& out) {
  out.timestamp_ns = timestamp_ns;
  out.pan_rad = pan_rad;
  out.points.clear();
  const StereoStatus status = check_pair(left, right, params_.camera);
  if (status != StereoStatus::kOk) {
    profile_.build(out.points, pan_rad, out.profile);
    return status;
  }
  const cv::Mat* l = nullptr;
  const cv::Mat* r = nullptr;
  to_grey(left, left_grey_, l);
  to_grey(right, right_grey_, r);
  if (rectifier_) {
    rectifier_->apply(*l, *r, left_rect_, right_rect_);
    l = &left_rect_;
    r = &right_rect_;
  }
  left_used_ = l;
  right_used_ = r;
  matcher_.match(*l, *r);
  extractor_.extract(matcher_.matches(), pan_rad, out.points);
  profile_.build(out.points, pan_rad, out.profile);
  return StereoStatus::kOk;
}

}  // namespace scooter::estimation
