// The extraction and stop rules of Moon, Miura, Shirai sec. 5 (see landmark_rules.hpp).
#include "planning/gaze/landmark_rules.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace scooter::planning {
namespace {

void require(bool ok, const char* field, double value, const char* expected) {
  if (ok) return;
  std::ostringstream message;
  message << "landmark rule parameter " << field << " = " << value << ": expected " << expected;
  throw std::invalid_argument(message.str());
}

}  // namespace

void LandmarkRuleParams::validate() const {
  require(std::isfinite(extract_edge_distance_m) && extract_edge_distance_m >= 0.0 &&
              extract_edge_distance_m <= 100.0,
          "extract_edge_distance_m", extract_edge_distance_m, "0..100 m");
  require(std::isfinite(extract_gaze_angle_rad) && extract_gaze_angle_rad >= 0.0 &&
              extract_gaze_angle_rad <= 180.0 * kDeg,
          "extract_gaze_angle_rad", extract_gaze_angle_rad, "0..pi rad");
  require(
      std::isfinite(stop_min_travel_m) && stop_min_travel_m >= 0.0 && stop_min_travel_m <= 1000.0,
      "stop_min_travel_m", stop_min_travel_m, "0..1000 m");
  require(std::isfinite(stop_timeout_s) && stop_timeout_s > 0.0 && stop_timeout_s <= 600.0,
          "stop_timeout_s", stop_timeout_s, "(0, 600] s");
  require(std::isfinite(settle_rad) && settle_rad > 0.0 && settle_rad <= 180.0 * kDeg, "settle_rad",
          settle_rad, "(0, pi] rad");
  require(std::isfinite(standstill_m_s) && standstill_m_s > 0.0 && standstill_m_s <= 1.0,
          "standstill_m_s", standstill_m_s, "(0, 1] m/s");
}

const char* to_string(ExtractionTrigger trigger) {
  switch (trigger) {
    case ExtractionTrigger::kNone:
      return "none";
    case ExtractionTrigger::kNoLandmarks:
      return "no landmarks in view";
    case ExtractionTrigger::kEdgeNear:
      return "boundary edge nearer than d_th";
    case ExtractionTrigger::kGazeAngle:
      return "gaze angle beyond phi_th";
  }
  return "?";
}

ExtractionTrigger extraction_trigger(int landmarks_in_view, const EdgeGaze& edge,
                                     const LandmarkRuleParams& params) {
  // Moon, Miura, Shirai sec. 5, the three cases in their order.
  if (landmarks_in_view <= 0) return ExtractionTrigger::kNoLandmarks;
  if (edge.distance_m < params.extract_edge_distance_m) return ExtractionTrigger::kEdgeNear;
  if (!edge.in_view || std::abs(edge.view_pan_rad) > params.extract_gaze_angle_rad)
    return ExtractionTrigger::kGazeAngle;
  return ExtractionTrigger::kNone;
}

int landmarks_in_view(const estimation::LandmarkMap& store, int plane,
                      const estimation::RobotState& state, const estimation::StereoParams& stereo) {
  const estimation::CameraModel& cam = stereo.camera;
  if (!state.mean.allFinite()) return 0;
  int n = 0;
  for (const estimation::Landmark& lm : store.slots()) {
    if (lm.id == 0 || (plane >= 0 && lm.plane_index != plane) || !lm.world.allFinite()) continue;
    const Eigen::Vector2d q = estimation::world_to_head(state.mean, lm.world, stereo.head_offset_m);
    if (!(q.x() > 0.05) || q.norm() > stereo.max_range_m) continue;
    const Eigen::Vector2d i =
        estimation::project_point(state.mean, lm.world, cam, stereo.head_offset_m);
    const double ul = cam.cx_px + i.x(), ur = cam.cx_px + i.y(), d = i.x() - i.y();
    if (ul < 0.0 || ul > cam.width - 1.0 || ur < 0.0 || ur > cam.width - 1.0) continue;
    if (d < stereo.min_disparity_px || d > stereo.max_disparity_px) continue;
    ++n;
  }
  return n;
}

EdgeChoice choose_attentive_edge(std::span<const estimation::ReferencePlane> planes,
                                 const estimation::RobotState& state,
                                 const estimation::StereoParams& stereo,
                                 const estimation::LandmarkParams& landmarks,
                                 const EdgeGazeParams& gaze, const LandmarkRuleParams& rules) {
  EdgeChoice best;
  if (!state.mean.allFinite() || !state.covariance.allFinite()) return best;
  const double ct = std::cos(state.mean(2)), st = std::sin(state.mean(2));
  const Eigen::Vector2d viewer =
      state.mean.head<2>() +
      Eigen::Vector2d(ct * stereo.head_offset_m.x() - st * stereo.head_offset_m.y(),
                      st * stereo.head_offset_m.x() + ct * stereo.head_offset_m.y());
  EdgeGazeRequest request;
  request.pose = state.pose();
  request.current_pan_rad = state.mean(3);
  request.time_s = 0.0;
  for (int k = 0; k < static_cast<int>(planes.size()); ++k) {
    const estimation::ReferencePlane& plane = planes[static_cast<size_t>(k)];
    for (int e = 0; e < 2; ++e) {
      const AttentiveEdge edge = attentive_edge(planes, k, e);
      if (!edge.valid || !plane.edge_usable(e == 0 ? plane.m1 : plane.m2, viewer)) continue;
      request.edge = edge.position;
      request.edge_covariance = edge.covariance;
      request.aim = 0.5 * (edge.position + edge.other);
      const EdgeGaze g = edge_gaze(request, stereo, gaze);
      if (!g.in_view || g.distance_m < rules.extract_edge_distance_m ||
          g.distance_m > stereo.max_range_m ||
          std::abs(g.view_pan_rad) > rules.extract_gaze_angle_rad) {
        continue;
      }
      estimation::RobotState turned = state;
      turned.mean(3) = g.view_pan_rad;
      const double score = estimation::reference_plane_score(plane, turned, stereo, landmarks);
      if (!(score > 0.0)) continue;
      const bool better =
          !best.edge.valid || score > best.score ||
          (score == best.score && std::abs(g.view_pan_rad) < std::abs(best.gaze.view_pan_rad));
      if (better) {
        best.edge = edge;
        best.gaze = g;
        best.score = score;
      }
    }
  }
  return best;
}

StopAndGo::StopAndGo(const LandmarkRuleParams& params) : params_((params.validate(), params)) {}

void StopAndGo::reset() {
  state_ = State::kMoving;
  started_ns_ = stopped_ns_ = 0;
  have_stopped_before_ = false;
  last_stop_travel_m_ = 0.0;
  stops_ = timeouts_ = 0;
}

bool StopAndGo::request(double travel_m, int64_t now_ns) {
  if (!params_.stop_and_go || state_ != State::kMoving) return false;
  if (have_stopped_before_ && travel_m - last_stop_travel_m_ < params_.stop_min_travel_m)
    return false;
  state_ = State::kStopping;
  started_ns_ = now_ns;
  ++stops_;
  return true;
}

void StopAndGo::update(double speed_m_s, bool head_settled, double travel_m, int64_t now_ns) {
  if (state_ == State::kMoving) return;
  if (static_cast<double>(now_ns - started_ns_) * 1e-9 > params_.stop_timeout_s) {
    ++timeouts_;
    resume(travel_m);
    return;
  }
  // Stopped once the wheel stands and the head is on the edge: pairs from then on count.
  if (state_ == State::kStopping && std::abs(speed_m_s) < params_.standstill_m_s && head_settled) {
    state_ = State::kStopped;
    stopped_ns_ = now_ns;
  }
}

void StopAndGo::extraction_ran(double travel_m) {
  if (state_ == State::kStopped) resume(travel_m);
}

void StopAndGo::resume(double travel_m) {
  state_ = State::kMoving;
  have_stopped_before_ = true;
  last_stop_travel_m_ = travel_m;
}

}  // namespace scooter::planning
