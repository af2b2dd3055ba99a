// Which range-profile fixes the EKF may fuse: consecutive fixes from (nearly) the same view
// share the map points, the map's bias and most of the stereo errors, so they are not
// independent measurements (docs/results.md, teach: error correlation 0.24-0.83 frame to
// frame). A fix is fused only when the view has changed enough since the last fused one.
#pragma once

#include <cstdint>

namespace scooter::estimation {

struct ViewChangeParams {
  double min_travel_m = 0.0;     // front-wheel travel (either way) since the last fused fix
  double min_pan_rad = 0.0;      // or a pan change this large
  double min_heading_rad = 0.0;  // or a heading change this large
};

// All-zero params: every fix is due (the gate is open). Allocation-free.
class ViewChangeGate {
 public:
  // Throws std::invalid_argument naming the parameter unless each is finite and >= 0.
  explicit ViewChangeGate(const ViewChangeParams& params);

  // The front wheel travelled travel_m since the last call (odometry; its sign is ignored).
  void advance(double travel_m);
  // True when a fix taken now at this pan and heading sees a view the last fused fix did not:
  // the first fix after construction or reset(), or one of the changes reaches its threshold.
  bool due(double pan_rad, double heading_rad) const;
  // The fix taken now was fused: later ones are measured against this view.
  void fused(double pan_rad, double heading_rad);
  // Counts a fix held back because it was not due.
  void held_back() { ++held_back_; }
  // Forget the last fused view (a pose set from outside, a new map): the next fix is due.
  void reset();

  double travel_since_fused_m() const { return travel_m_; }
  uint64_t held_back_count() const { return held_back_; }
  const ViewChangeParams& params() const { return params_; }

 private:
  ViewChangeParams params_;
  bool have_view_ = false;
  double travel_m_ = 0.0;
  double pan_rad_ = 0.0;
  double heading_rad_ = 0.0;
  uint64_t held_back_ = 0;
};

}  // namespace scooter::estimation
