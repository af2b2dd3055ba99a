// The range profile of one observation (Kidono, Miura, Shirai 2002, Fig. 5): distance from
// the stereo head's centre to the nearest object point per viewing direction across the
// field of view, max range where nothing was seen. Localization matches it to the map's.
#pragma once

#include <vector>

#include "estimation/observation.hpp"
#include "estimation/stereo_params.hpp"

namespace scooter::estimation {

class RangeProfileBuilder {
 public:
  // Bins: params.range_bins equal angular bins across the horizontal field of view, or
  // with 0 bins as wide as the central image column (about one per column, and no empty
  // bin between neighbouring columns on one surface). Throws std::invalid_argument.
  explicit RangeProfileBuilder(const StereoParams& params);

  int bins() const { return bins_; }
  // Head-frame bearing (+ = left) of bin i's centre, ascending.
  double head_bearing(int bin) const { return first_rad_ + (bin + 0.5) * width_rad_; }

  // Sizes `profile`'s vectors once (start-up); build() then never allocates.
  void prepare(RangeProfile& profile) const;
  // Fills `profile` for head angle pan_rad from robot-frame object points.
  void build(const std::vector<ObjectPoint>& points, double pan_rad, RangeProfile& profile) const;

 private:
  StereoParams params_;
  int bins_ = 0;
  double first_rad_ = 0.0;  // head-frame bearing of the right edge of the field of view
  double width_rad_ = 0.0;
};

}  // namespace scooter::estimation
