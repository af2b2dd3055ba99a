// Object-point extraction and the stereo uncertainty model of Kidono, Miura, Shirai 2002.
#include "estimation/object_points.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace scooter::estimation {

Eigen::Vector2d stereo_position(double xl_px, double xr_px, double focal_px, double baseline_m) {
  // Eq. (2): x_r = 1 / (X_l - X_r) [a (X_l + X_r), 2 a f]^T, lateral (to the right) and depth.
  // Head frame: forward = depth, left = -lateral.
  const double a = baseline_m / 2.0;
  const double d = xl_px - xr_px;
  return {2.0 * a * focal_px / d, -a * (xl_px + xr_px) / d};
}

Eigen::Matrix2d stereo_position_jacobian(double xl_px, double xr_px, double focal_px,
                                         double baseline_m) {
  const double a = baseline_m / 2.0;
  const double d = xl_px - xr_px;
  const double d2 = d * d;
  Eigen::Matrix2d j;
  // forward = 2 a f / d
  j(0, 0) = -2.0 * a * focal_px / d2;
  j(0, 1) = 2.0 * a * focal_px / d2;
  // left = -a (X_l + X_r) / d
  j(1, 0) = 2.0 * a * xr_px / d2;
  j(1, 1) = -2.0 * a * xl_px / d2;
  return j;
}

Eigen::Matrix2d stereo_covariance(double xl_px, double xr_px, double focal_px, double baseline_m,
                                  double sigma_px) {
  // Eq. (3): Lambda_I = diag(sigma_Xl^2, sigma_Xr^2); Eq. (4): Lambda_r = J Lambda_I J^T.
  const Eigen::Matrix2d j = stereo_position_jacobian(xl_px, xr_px, focal_px, baseline_m);
  return sigma_px * sigma_px * j * j.transpose();
}

int bin_threshold(const StereoParams& params, int disparity_bin) {
  const double scaled = std::ceil(params.histogram_votes_per_px * disparity_bin - 1e-9);
  return std::max(params.histogram_threshold, static_cast<int>(std::min(scaled, 65535.0)));
}

ObjectPointExtractor::ObjectPointExtractor(const StereoParams& params) : params_(params) {
  params_.validate();
  const auto width = static_cast<size_t>(params_.camera.width);
  bins_ = params_.max_disparity_px + 2;  // lround(d) of d in [min - 0.5, max + 0.5]
  histogram_.assign(width * static_cast<size_t>(bins_), 0);
  own_.assign(width * static_cast<size_t>(bins_), 0);
  bin_threshold_.resize(static_cast<size_t>(bins_));
  for (int b = 0; b < bins_; ++b) {
    bin_threshold_[static_cast<size_t>(b)] =
        static_cast<uint16_t>(std::min(bin_threshold(params_, b), 65535));
  }
  selected_.assign(width, -1);
  sum_.assign(width, 0.0);
  count_.assign(width, 0);
  kept_.assign(width * static_cast<size_t>(params_.camera.height), 0);
}

void ObjectPointExtractor::extract(const std::vector<StereoMatch>& matches, double pan_rad,
                                   std::vector<ObjectPoint>& points) {
  stats_ = ObjectPointStats{};
  points.clear();
  std::fill(histogram_.begin(), histogram_.end(), uint16_t{0});
  std::fill(own_.begin(), own_.end(), uint8_t{0});
  const CameraModel& cam = params_.camera;

  // Vote: 3-D point of each match (height from the row), floor and ceiling removed.
  auto fate = [&](const StereoMatch& m) {
    return match_use(params_, m.x_right, m.y, m.disparity_px);
  };
  // The fate of each match is kept for the second pass (it costs two divisions); a list
  // longer than any matcher of this image size gives is judged again instead.
  const bool cached = matches.size() <= kept_.size();
  for (size_t i = 0; i < matches.size(); ++i) {
    const StereoMatch& m = matches[i];
    const MatchUse f = fate(m);
    if (cached) kept_[i] = f == MatchUse::kVote ? 1 : 0;
    switch (f) {
      case MatchUse::kVote:
        break;
      case MatchUse::kInvalid:
        continue;
      case MatchUse::kBeyondRange:
        ++stats_.beyond_range;
        continue;
      case MatchUse::kFloor:
        ++stats_.floor;
        continue;
      case MatchUse::kCeiling:
        ++stats_.ceiling;
        continue;
    }
    const int bin = round_positive(m.disparity_px);  // > 0: fate() checked it
    if (bin < 0 || bin >= bins_) continue;
    // A match votes in its own column and both neighbours: edge features are sparse
    // along a row (one per edge crossing), so a near surface with coarse texture would
    // otherwise lose columns to the finer-textured background above or below it. A
    // column only takes a disparity it has a match of its own near (own_), so votes do
    // not spill past an object's edge.
    own_[static_cast<size_t>(m.x_right) * static_cast<size_t>(bins_) + static_cast<size_t>(bin)] =
        1;
    for (int x = std::max(0, m.x_right - 1); x <= std::min(cam.width - 1, m.x_right + 1); ++x) {
      uint16_t& cell = histogram_[static_cast<size_t>(x) * static_cast<size_t>(bins_) +
                                  static_cast<size_t>(bin)];
      if (cell < UINT16_MAX) ++cell;
    }
    ++stats_.used;
  }

  // Per column: the largest disparity (nearest object) whose count reaches the threshold.
  // A bin counts its neighbours' votes too (matches within +-1 px), so a surface whose
  // disparity sits on a bin boundary is not split into two halves that each miss the
  // threshold; the selected disparity is then the local mode among those three bins.
  for (int x = 0; x < cam.width; ++x) {
    const size_t row = static_cast<size_t>(x) * static_cast<size_t>(bins_);
    const uint16_t* h = histogram_.data() + row;
    const uint8_t* own = own_.data() + row;
    int16_t chosen = -1;
    for (int b = bins_ - 1; b >= 0; --b) {
      const int below = b > 0 ? h[b - 1] : 0;
      const int above = b + 1 < bins_ ? h[b + 1] : 0;
      if (below + h[b] + above < bin_threshold_[static_cast<size_t>(b)]) continue;
      if (!own[b] && !(b > 0 && own[b - 1]) && !(b + 1 < bins_ && own[b + 1])) continue;
      int mode = b + 1 < bins_ ? b + 1 : b;
      for (int k = mode - 1; k >= std::max(0, b - 1); --k) {
        if (h[k] > h[mode]) mode = k;
      }
      chosen = static_cast<int16_t>(mode);
      break;
    }
    selected_[static_cast<size_t>(x)] = chosen;
    sum_[static_cast<size_t>(x)] = 0.0;
    count_[static_cast<size_t>(x)] = 0;
  }
  // The column's disparity is the mean of the sub-pixel disparities of its voters within
  // 1 px of the selected bin.
  for (size_t i = 0; i < matches.size(); ++i) {
    const StereoMatch& m = matches[i];
    if (cached ? kept_[i] == 0 : fate(m) != MatchUse::kVote) continue;
    for (int c = std::max(0, m.x_right - 1); c <= std::min(cam.width - 1, m.x_right + 1); ++c) {
      const auto x = static_cast<size_t>(c);
      if (selected_[x] < 0 || std::abs(static_cast<double>(m.disparity_px) - selected_[x]) > 1.0)
        continue;
      sum_[x] += static_cast<double>(m.disparity_px);
      ++count_[x];
    }
  }

  const Eigen::Rotation2Dd pan(pan_rad);
  const Eigen::Matrix2d rotation = pan.toRotationMatrix();
  for (int x = 0; x < cam.width; ++x) {
    const auto i = static_cast<size_t>(x);
    if (selected_[i] < 0 || count_[i] == 0) continue;
    const double d = sum_[i] / count_[i];
    // The range limit on the column's estimate, not on its voters one by one (see
    // StereoParams::range_vote_margin_px).
    if (cam.focal_px * cam.baseline_m / d > params_.max_range_m) {
      ++stats_.beyond_range_columns;
      continue;
    }
    const double xr = x - cam.cx_px;
    const double xl = xr + d;
    const Eigen::Vector2d head = stereo_position(xl, xr, cam.focal_px, cam.baseline_m);
    const Eigen::Matrix2d cov =
        stereo_covariance(xl, xr, cam.focal_px, cam.baseline_m, params_.sigma_disparity_px);
    ObjectPoint p;
    // Into the robot frame: rotate by the pan angle about the head axis, then the offset.
    p.position = params_.head_offset_m + rotation * head;
    p.covariance = rotation * cov * rotation.transpose();
    p.disparity_px = static_cast<float>(d);
    p.column = x;
    if (!p.position.allFinite() || !p.covariance.allFinite()) continue;
    points.push_back(p);
  }
  stats_.columns = static_cast<int>(points.size());
}

}  // namespace scooter::estimation
