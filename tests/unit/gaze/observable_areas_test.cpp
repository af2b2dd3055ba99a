// Observable areas (Kidono, Miura, Shirai 2002, sec. 3.2.1) on hand-made teach histories.
#include "planning/gaze/observable_areas.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <numbers>
#include <vector>

#include "tests/unit/gaze/gaze_scene.hpp"

namespace scooter::planning {
namespace {

using testing::kDeg;
using testing::map_point;
using testing::pose;
namespace est = scooter::estimation;

struct Fixture {
  est::ObjectMap map{est::MapParams{}};
  est::ViewpointHistory history{est::ViewpointParams{}};
  ViewModel view{testing::stereo_params()};
  est::PointId point = *map.insert(map_point(0.0, 0.0));

  // A viewpoint at (x, y) looking at the point (pan 0, heading towards it) that saw it.
  void saw_from(double x, double y, bool saw = true) {
    const double heading = std::atan2(-y, -x);
    const est::PointId ids[] = {point};
    history.add(0, pose(x, y, heading), 0.0,
                saw ? std::span<const est::PointId>(ids) : std::span<const est::PointId>());
  }
  // A viewpoint at (x, y) looking away from the point that did not see it.
  void looked_away_from(double x, double y) {
    history.add(0, pose(x, y, std::atan2(y, x)), 0.0, {});
  }
};

TEST(ObservableAreas, PointSeenFromTwoConsecutiveViewpointsIsObservableBetweenThem) {
  Fixture f;
  f.saw_from(-2.0, 2.0);  // A: bearing 135 deg from the point
  f.saw_from(2.0, 2.0);   // B: bearing 45 deg
  const ObservableAreas areas(f.map, f.history, f.view, {});
  EXPECT_EQ(areas.sightings(f.point), 2u);
  EXPECT_TRUE(areas.observable(f.point, {0.0, 3.0}));    // between A and B
  EXPECT_TRUE(areas.observable(f.point, {0.5, 1.0}));    // between, nearer the point
  EXPECT_TRUE(areas.observable(f.point, {-4.0, 4.0}));   // on the line through A, beyond it
  EXPECT_FALSE(areas.observable(f.point, {0.0, -3.0}));  // the opposite side
  EXPECT_FALSE(areas.observable(f.point, {-3.0, 0.0}));  // outside the span
  EXPECT_FALSE(areas.observable(f.point, {3.0, -1.0}));
  ASSERT_EQ(areas.sectors(f.point).size(), 1u);
  const auto sector = areas.sectors(f.point)[0];
  const double tol = ObservableAreaParams{}.tolerance_rad;
  EXPECT_NEAR(sector.start_rad, 45.0 * kDeg - tol, 1e-5);
  EXPECT_NEAR(sector.width_rad, 90.0 * kDeg + 2.0 * tol, 1e-5);
}

TEST(ObservableAreas, SingleSightingIsARayWithTolerance) {
  Fixture f;
  f.saw_from(-2.0, 2.0);
  const ObservableAreas areas(f.map, f.history, f.view, {});
  EXPECT_TRUE(areas.observable(f.point, {-1.0, 1.0}));
  EXPECT_TRUE(areas.observable(f.point, {-3.0, 3.1}));   // 1 deg off the line
  EXPECT_FALSE(areas.observable(f.point, {0.0, 3.0}));   // 45 deg off
  EXPECT_FALSE(areas.observable(f.point, {-3.0, 2.0}));  // 11 deg off
}

TEST(ObservableAreas, AViewpointThatHadThePointInViewAndMissedItBreaksTheSpan) {
  Fixture f;
  f.saw_from(-2.0, 2.0);
  f.saw_from(0.0, 2.83, /*saw=*/false);  // looked at it, did not see it (occluded)
  f.saw_from(2.0, 2.0);
  const ObservableAreas areas(f.map, f.history, f.view, {});
  EXPECT_FALSE(areas.observable(f.point, {-1.0, 3.0}));
  EXPECT_TRUE(areas.observable(f.point, {-2.0, 2.0}));
  EXPECT_TRUE(areas.observable(f.point, {2.0, 2.0}));
}

TEST(ObservableAreas, AViewpointThatLookedElsewhereIsBridged) {
  Fixture f;
  f.saw_from(-2.0, 2.0);
  f.looked_away_from(0.0, 2.83);  // the sweeping head looked away
  f.saw_from(2.0, 2.0);
  const ObservableAreas bridged(f.map, f.history, f.view, {});
  EXPECT_TRUE(bridged.observable(f.point, {-1.0, 3.0}));
  ObservableAreaParams strict;
  strict.bridge_viewpoints = 0;  // the paper's literal "two consecutive viewpoints"
  const ObservableAreas literal(f.map, f.history, f.view, strict);
  EXPECT_FALSE(literal.observable(f.point, {-1.0, 3.0}));
}

TEST(ObservableAreas, SightingsAllAroundMergeIntoTheFullCircle) {
  Fixture f;
  for (int k = 0; k <= 12; ++k) {
    const double a = k * 30.0 * kDeg;
    f.saw_from(3.0 * std::cos(a), 3.0 * std::sin(a));
  }
  const ObservableAreas areas(f.map, f.history, f.view, {});
  ASSERT_EQ(areas.sectors(f.point).size(), 1u);
  EXPECT_NEAR(areas.sectors(f.point)[0].width_rad, 2.0 * std::numbers::pi, 1e-5);
  for (int k = 0; k < 36; ++k) {
    const double a = k * 10.0 * kDeg + 0.01;
    EXPECT_TRUE(areas.observable(f.point, {2.0 * std::cos(a), 2.0 * std::sin(a)})) << k;
  }
}

TEST(ObservableAreas, SpanAcrossTheWrapOfTheBearing) {
  Fixture f;
  f.saw_from(-3.0, 0.5);   // bearing 170.5 deg
  f.saw_from(-3.0, -0.5);  // bearing -170.5 deg: the shorter arc crosses 180 deg
  const ObservableAreas areas(f.map, f.history, f.view, {});
  EXPECT_TRUE(areas.observable(f.point, {-3.0, 0.0}));
  EXPECT_FALSE(areas.observable(f.point, {3.0, 0.0}));
  EXPECT_FALSE(areas.observable(f.point, {0.0, 3.0}));
}

TEST(ObservableAreas, UnknownDeletedAndUnseenPointsAreNotObservable) {
  Fixture f;
  const est::PointId unseen = *f.map.insert(map_point(1.0, 1.0));
  const est::PointId gone = *f.map.insert(map_point(-1.0, 1.0));
  f.saw_from(-2.0, 2.0);
  {
    const est::PointId ids[] = {f.point, gone};
    f.history.add(0, pose(-2.0, 2.0, 0.0), 0.0, ids);
  }
  f.map.erase(gone);
  const ObservableAreas areas(f.map, f.history, f.view, {});
  EXPECT_FALSE(areas.observable(unseen, {-2.0, 2.0}));
  EXPECT_FALSE(areas.observable(gone, {-2.0, 2.0}));
  EXPECT_FALSE(areas.observable(est::PointId{}, {-2.0, 2.0}));
  EXPECT_FALSE(areas.observable(est::PointId{123456, 1}, {-2.0, 2.0}));
  EXPECT_EQ(areas.points(), 1u);
  EXPECT_EQ(areas.sightings(f.point), 2u);
  EXPECT_GT(areas.memory_bytes(), 0u);
}

TEST(ObservableAreas, PointStoreVisitsEveryPointInTheBoxOnce) {
  est::ObjectMap map{est::MapParams{}};
  est::ViewpointHistory history{est::ViewpointParams{}};
  std::vector<est::PointId> ids;
  for (int i = 0; i < 400; ++i) {
    ids.push_back(*map.insert(map_point(0.37 * (i % 20) - 3.0, 0.53 * (i / 20) - 5.0)));
  }
  history.add(0, pose(0.0, 0.0, 0.0), 0.0, ids);
  const ObservableAreas areas(map, history, ViewModel(testing::stereo_params()), {});
  EXPECT_EQ(areas.points(), 400u);
  const Eigen::Vector2d lo(-1.0, -2.0), hi(1.5, 3.0);
  std::vector<uint32_t> visited;
  areas.for_each_in_box(lo, hi, [&](const AreaPoint& p) {
    visited.push_back(p.id.slot);
    const est::MapPoint* m = map.find(p.id);
    ASSERT_NE(m, nullptr);
    EXPECT_EQ(m->position, Eigen::Vector2d(p.x, p.y));
    EXPECT_EQ(m->covariance(0, 1), p.cxy);
  });
  std::sort(visited.begin(), visited.end());
  EXPECT_EQ(std::adjacent_find(visited.begin(), visited.end()), visited.end());  // once each
  std::size_t inside = 0;
  map.for_each([&](est::PointId id, const est::MapPoint& m) {
    const bool in =
        (m.position.array() >= lo.array()).all() && (m.position.array() <= hi.array()).all();
    if (!in) return;
    ++inside;
    EXPECT_TRUE(std::binary_search(visited.begin(), visited.end(), id.slot)) << id.slot;
  });
  EXPECT_GT(inside, 20u);
  EXPECT_LT(visited.size(), 2 * inside + 100);  // a superset, not the whole map
}

TEST(ObservableAreas, BadParametersAreNamed) {
  Fixture f;
  ObservableAreaParams p;
  p.tolerance_rad = -0.1;
  EXPECT_THROW(
      {
        try {
          ObservableAreas(f.map, f.history, f.view, p);
        } catch (const std::invalid_argument& e) {
          EXPECT_NE(std::string(e.what()).find("tolerance_rad = -0.1"), std::string::npos)
              << e.what();
          throw;
        }
      },
      std::invalid_argument);
  p = {};
  p.cell_size_m = 0.0;
  EXPECT_THROW(
      {
        try {
          ObservableAreas(f.map, f.history, f.view, p);
        } catch (const std::invalid_argument& e) {
          EXPECT_NE(std::string(e.what()).find("cell_size_m = 0"), std::string::npos) << e.what();
          throw;
        }
      },
      std::invalid_argument);
  p = {};
  p.bridge_viewpoints = -1;
  EXPECT_THROW(
      {
        try {
          ObservableAreas(f.map, f.history, f.view, p);
        } catch (const std::invalid_argument& e) {
          EXPECT_NE(std::string(e.what()).find("bridge_viewpoints = -1"), std::string::npos)
              << e.what();
          throw;
        }
      },
      std::invalid_argument);
}

}  // namespace
}  // namespace scooter::planning
