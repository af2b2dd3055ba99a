// The object-point stage's column rule (Kidono, Miura, Shirai 2002, sec. 2.2) on hand-made
// matches: the range limit applied to a column's disparity rather than to each match, and
// the range-dependent histogram threshold, plus the range checks of their parameters.
#include "estimation/object_points.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace scooter::estimation {
namespace {

// f = 500 px, baseline 0.12 m: f b = 60 px m, so 6 m (the default max range) is 10 px.
StereoParams params() {
  StereoParams p;
  p.camera.focal_px = 500.0;
  p.camera.baseline_m = 0.12;
  p.camera_height_m = 1.0;
  p.max_range_m = 6.0;
  return p;
}

// `count` matches in column x on every second row from y0, disparities from `disparity`
// in turn (all of them near the optical axis' height: no floor or ceiling).
void add_column(std::vector<StereoMatch>& matches, int x, int y0, int count,
                const std::vector<float>& disparity) {
  for (int i = 0; i < count; ++i) {
    matches.push_back({static_cast<int16_t>(x), static_cast<int16_t>(y0 + 2 * i),
                       disparity[static_cast<size_t>(i) % disparity.size()], 50});
  }
}

std::vector<ObjectPoint> extract(const StereoParams& p, const std::vector<StereoMatch>& matches,
                                 ObjectPointStats* stats = nullptr) {
  ObjectPointExtractor extractor(p);
  std::vector<ObjectPoint> points;
  points.reserve(static_cast<size_t>(p.camera.width));
  extractor.extract(matches, 0.0, points);
  if (stats != nullptr) *stats = extractor.stats();
  return points;
}

TEST(ObjectPoints, RangeLimitAppliesToTheColumnsDisparityNotToEachMatch) {
  // A wall at 6.06 m (mean disparity 9.9 px) whose matches scatter by +-0.3 px.
  std::vector<StereoMatch> matches;
  add_column(matches, 300, 220, 20, {9.6f, 10.2f});

  StereoParams per_match = params();
  per_match.range_vote_margin_px = 0.0;
  // Cut one by one, only the 10.2 px half votes: a phantom surface at 5.88 m.
  const std::vector<ObjectPoint> cut = extract(per_match, matches);
  ASSERT_EQ(cut.size(), 1u);
  EXPECT_NEAR(cut[0].disparity_px, 10.2, 1e-4);

  StereoParams per_column = params();
  per_column.range_vote_margin_px = 1.0;
  ObjectPointStats stats;
  EXPECT_TRUE(extract(per_column, matches, &stats).empty());
  EXPECT_EQ(stats.beyond_range_columns, 1);
  EXPECT_EQ(stats.beyond_range, 0);

  // The same scatter just inside the range (mean 10.4 px, 5.77 m) keeps its column, at
  // the mean of all its matches.
  std::vector<StereoMatch> inside;
  add_column(inside, 300, 220, 20, {10.1f, 10.7f});
  const std::vector<ObjectPoint> kept = extract(per_column, inside);
  ASSERT_EQ(kept.size(), 1u);
  EXPECT_NEAR(kept[0].disparity_px, 10.4, 1e-4);
  EXPECT_NEAR(kept[0].position.x(), 60.0 / 10.4, 1e-3);

  // Matches more than the margin beyond the range never vote.
  std::vector<StereoMatch> far;
  add_column(far, 300, 220, 20, {8.8f});
  EXPECT_TRUE(extract(per_column, far, &stats).empty());
  EXPECT_EQ(stats.beyond_range, 20);
}

TEST(ObjectPoints, BinThresholdGrowsWithDisparityAboveTheFlatOne) {
  StereoParams p = params();
  p.histogram_votes_per_px = 0.0;
  EXPECT_EQ(bin_threshold(p, 10), 4);
  EXPECT_EQ(bin_threshold(p, 60), 4);
  p.histogram_votes_per_px = 0.2;
  EXPECT_EQ(bin_threshold(p, 10), 4);
  EXPECT_EQ(bin_threshold(p, 20), 4);
  EXPECT_EQ(bin_threshold(p, 40), 8);
  EXPECT_EQ(bin_threshold(p, 41), 9);
  p.histogram_threshold = 10;
  EXPECT_EQ(bin_threshold(p, 40), 10);
}

TEST(ObjectPoints, RangeDependentThresholdRejectsAWeakNearBinAndKeepsTheWallBehind) {
  // Column 200: a wall at 12 px (5 m) with 30 matches, and 6 matches at 40 px (1.5 m), as a
  // period-shifted match repeated down a column gives.
  std::vector<StereoMatch> matches;
  add_column(matches, 200, 200, 30, {12.0f});
  add_column(matches, 200, 300, 6, {40.0f});

  StereoParams flat = params();
  flat.histogram_votes_per_px = 0.0;
  const std::vector<ObjectPoint> nearest = extract(flat, matches);
  // Only column 200 has matches of its own (its neighbours take its votes but no point).
  ASSERT_EQ(nearest.size(), 1u);
  EXPECT_NEAR(nearest[0].disparity_px, 40.0, 1e-4);

  StereoParams scaled = params();
  scaled.histogram_votes_per_px = 0.2;  // 40 px needs 8 votes
  const std::vector<ObjectPoint> wall = extract(scaled, matches);
  ASSERT_EQ(wall.size(), 1u);
  EXPECT_NEAR(wall[0].disparity_px, 12.0, 1e-4);

  // A near surface with the votes a real one has keeps its column.
  add_column(matches, 200, 320, 4, {40.0f});
  const std::vector<ObjectPoint> near_surface = extract(scaled, matches);
  ASSERT_EQ(near_surface.size(), 1u);
  EXPECT_NEAR(near_surface[0].disparity_px, 40.0, 1e-4);
}

void expect_invalid(const StereoParams& p, const std::string& field, const std::string& range) {
  try {
    p.validate();
    FAIL() << "accepted " << field;
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(field), std::string::npos) << what;
    EXPECT_NE(what.find(range), std::string::npos) << what;
  }
}

TEST(ObjectPoints, OutOfRangeColumnRuleParametersAreNamedErrors) {
  StereoParams p = params();
  p.histogram_votes_per_px = -0.5;
  expect_invalid(p, "histogram_votes_per_px", "0..100");
  p.histogram_votes_per_px = std::numeric_limits<double>::quiet_NaN();
  expect_invalid(p, "histogram_votes_per_px", "0..100");
  p = params();
  p.range_vote_margin_px = 20.0;
  expect_invalid(p, "range_vote_margin_px", "0..16 px");
  p.range_vote_margin_px = std::numeric_limits<double>::infinity();
  expect_invalid(p, "range_vote_margin_px", "0..16 px");
  EXPECT_THROW(ObjectPointExtractor{p}, std::invalid_argument);
}

}  // namespace
}  // namespace scooter::estimation
