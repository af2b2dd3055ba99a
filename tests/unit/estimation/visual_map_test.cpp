// The visual map's pieces with numbers: the edge density against direct summation, candidates
// at textured blobs, PCA reconstruction, the iterative recovery of c on exactly linear
// landmarks, outlier rejection, Kalman merging, bad input; and a whole map learned from
// synthetic images whose content shifts with the camera position.
#include "estimation/visual_map.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>
#include <stdexcept>
#include <string>

#include "estimation/attention.hpp"

namespace scooter::estimation {
namespace {

cv::Mat noise_image(int w, int h, unsigned seed) {
  cv::Mat im(h, w, CV_8UC1);
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> d(0, 255);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) im.at<uint8_t>(y, x) = static_cast<uint8_t>(d(rng));
  }
  return im;
}

// A flat grey image with textured squares at the given centres.
cv::Mat blobs_image(int w, int h, const std::vector<cv::Point>& centres, int half, unsigned seed) {
  cv::Mat im(h, w, CV_8UC1, cv::Scalar(128));
  const cv::Mat tex = noise_image(2 * half + 1, 2 * half + 1, seed);
  for (const cv::Point& c : centres) {
    tex.copyTo(im(cv::Rect(c.x - half, c.y - half, 2 * half + 1, 2 * half + 1)));
  }
  return im;
}

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(AttentionOperator, IntegralImageDensityEqualsDirectSum) {
  const cv::Mat im = noise_image(96, 72, 3);
  AttentionParams p;
  p.window_px = 9;
  p.suppression_px = 4;
  p.border_px = 4;
  AttentionOperator op(p, im.cols, im.rows);
  op.detect(im);
  cv::Mat gx, gy, mag;
  edge_magnitude(im, gx, gy, mag);
  int checked = 0;
  for (int y = 0; y < im.rows; y += 5) {
    for (int x = 0; x < im.cols; x += 3) {
      EXPECT_DOUBLE_EQ(op.density().at<float>(y, x), edge_density_brute_force(mag, 9, x, y))
          << "at " << x << "," << y;
      ++checked;
    }
  }
  EXPECT_GT(checked, 300);
  EXPECT_GT(op.density().at<float>(36, 48), 0.0f);
}

TEST(AttentionOperator, CandidatesAreTheTexturedBlobsStrongestFirst) {
  const std::vector<cv::Point> centres = {{40, 40}, {150, 60}, {90, 130}};
  cv::Mat im = blobs_image(200, 170, centres, 8, 5);
  // The third blob with half the contrast: weaker edges, last.
  cv::Mat roi = im(cv::Rect(90 - 8, 130 - 8, 17, 17));
  roi.convertTo(roi, CV_8U, 0.5, 64);
  AttentionParams p;
  p.window_px = 21;
  p.suppression_px = 10;
  p.max_candidates = 10;
  p.border_px = 12;
  p.min_density_fraction = 0.2;
  AttentionOperator op(p, im.cols, im.rows);
  const auto& c = op.detect(im);
  ASSERT_EQ(c.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    bool near = false;
    for (const cv::Point& q : centres)
      near |= std::abs(c[i].x - q.x) <= 2 && std::abs(c[i].y - q.y) <= 2;
    EXPECT_TRUE(near) << c[i].x << "," << c[i].y;
  }
  EXPECT_GE(c[0].density, c[1].density);
  EXPECT_GE(c[1].density, c[2].density);
  EXPECT_NEAR(c[2].x, 90, 2);
  EXPECT_NEAR(c[2].y, 130, 2);
  // A flat image has none.
  EXPECT_TRUE(op.detect(cv::Mat(170, 200, CV_8UC1, cv::Scalar(90))).empty());
}

TEST(AttentionOperator, RefusesBadParametersAndImages) {
  AttentionParams p;
  p.window_px = 20;
  EXPECT_NE(message_of([&] { AttentionOperator(p, 100, 100); }).find("window_px = 20"),
            std::string::npos);
  p = {};
  AttentionOperator op(p, 100, 80);
  EXPECT_NE(message_of([&] { op.detect(cv::Mat(80, 99, CV_8UC1)); }).find("100x80"),
            std::string::npos);
  EXPECT_NE(message_of([&] { op.detect(cv::Mat(80, 100, CV_8UC3)); }).find("8-bit grey"),
            std::string::npos);
}

TEST(AppearanceEncoding, UnitLengthZeroMeanAndNoneAtTheBorderOrFlat) {
  const cv::Mat im = noise_image(40, 40, 9);
  const auto v = appearance_vector(im, 20, 20, 7, true);
  ASSERT_TRUE(v.has_value());
  EXPECT_EQ(v->size(), 49);
  EXPECT_NEAR(v->norm(), 1.0, 1e-12);
  EXPECT_NEAR(v->sum(), 0.0, 1e-9);
  // Brighter by a factor and an offset: the same vector.
  cv::Mat lit;
  im.convertTo(lit, CV_8U, 0.5, 20);
  const auto w = appearance_vector(lit, 20, 20, 7, true);
  EXPECT_LT((*v - *w).norm(), 0.05);
  EXPECT_FALSE(appearance_vector(im, 2, 20, 7, true).has_value());
  EXPECT_FALSE(appearance_vector(cv::Mat(40, 40, CV_8UC1, cv::Scalar(7)), 20, 20, 7, true));
  EXPECT_TRUE(appearance_vector(cv::Mat(40, 40, CV_8UC1, cv::Scalar(7)), 20, 20, 7, false));
}

TEST(PrincipalDirections, ReconstructThePrototypesTheySpan) {
  std::mt19937 rng(4);
  std::normal_distribution<double> n(0.0, 1.0);
  // Ten prototypes in a 4-dimensional subspace of R^50.
  Eigen::MatrixXd basis(50, 4), mix(4, 10);
  for (int i = 0; i < basis.size(); ++i) basis.data()[i] = n(rng);
  for (int i = 0; i < mix.size(); ++i) mix.data()[i] = n(rng);
  const Eigen::MatrixXd protos = basis * mix;
  const Eigen::MatrixXd u = principal_directions(protos, 20);
  EXPECT_EQ(u.cols(), 4);  // no more than they span
  EXPECT_LT((u.transpose() * u - Eigen::MatrixXd::Identity(4, 4)).norm(), 1e-9);
  EXPECT_LT((u * (u.transpose() * protos) - protos).norm(), 1e-9 * protos.norm());
  // Two directions: the best rank-2 reconstruction (Eckart-Young) leaves the smaller two.
  const Eigen::MatrixXd u2 = principal_directions(protos, 2);
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(protos);
  const double rest = std::hypot(svd.singularValues()[2], svd.singularValues()[3]);
  EXPECT_NEAR((u2 * (u2.transpose() * protos) - protos).norm(), rest, 1e-9 * protos.norm());
}

// Feature vectors f = [k; c] with k = a + B c (exactly linear in the position) for known c.
Eigen::MatrixXd linear_landmark(const Eigen::VectorXd& a, const Eigen::MatrixXd& b,
                                const std::vector<Eigen::Vector2d>& cs) {
  Eigen::MatrixXd f(a.size() + 2, static_cast<Eigen::Index>(cs.size()));
  for (size_t i = 0; i < cs.size(); ++i) {
    f.col(static_cast<Eigen::Index>(i)) << a + b * cs[i], cs[i];
  }
  return f;
}

TEST(LandmarkSubspace, IterativeReconstructionConvergesToTheTruePosition) {
  std::mt19937 rng(8);
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::VectorXd a(6);
  Eigen::MatrixXd b(6, 2);
  for (int i = 0; i < a.size(); ++i) a[i] = n(rng);
  for (int i = 0; i < b.size(); ++i) b.data()[i] = n(rng);
  std::vector<Eigen::Vector2d> cs;
  for (int i = 0; i < 5; ++i) {
    for (int j = 0; j < 5; ++j) cs.emplace_back(-0.8 + 0.4 * i, -0.8 + 0.4 * j);
  }
  // Affine data of 2 degrees of freedom spans 3 dimensions uncentred.
  const LandmarkSubspace sub(linear_landmark(a, b, cs), 3);
  const Eigen::Vector2d truth(0.33, -0.51);  // between the samples
  const Eigen::VectorXd known = a + b * truth;
  const auto r = sub.recover(known, Eigen::Vector2d::Zero(), 10000, 1e-12);
  EXPECT_TRUE(r.converged);
  EXPECT_GT(r.iterations, 1);  // the first reconstruction is not yet the answer
  EXPECT_LT((r.c - truth).norm(), 1e-6);
  EXPECT_LT((sub.fixed_point(known) - truth).norm(), 1e-9);
  // From another start the same fixed point.
  EXPECT_LT((sub.recover(known, Eigen::Vector2d(5.0, 5.0), 10000, 1e-12).c - truth).norm(), 1e-6);
  // With too few iterations it reports that it did not converge.
  EXPECT_FALSE(sub.recover(known, Eigen::Vector2d(5.0, 5.0), 1, 1e-12).converged);
}

TEST(LandmarkSubspace, NoisyObservationsGiveTheLeastSquaresFixedPoint) {
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::VectorXd a(8);
  Eigen::MatrixXd b(8, 2);
  for (int i = 0; i < a.size(); ++i) a[i] = n(rng);
  for (int i = 0; i < b.size(); ++i) b.data()[i] = n(rng);
  std::vector<Eigen::Vector2d> cs;
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 6; ++j) cs.emplace_back(0.2 * i - 0.5, 0.2 * j - 0.5);
  }
  Eigen::MatrixXd f = linear_landmark(a, b, cs);
  for (Eigen::Index i = 0; i < f.rows() - 2; ++i) {
    for (Eigen::Index j = 0; j < f.cols(); ++j) f(i, j) += 0.01 * n(rng);
  }
  const LandmarkSubspace sub(f, 3);
  const Eigen::Vector2d truth(0.1, 0.27);
  const auto r = sub.recover(a + b * truth, Eigen::Vector2d::Zero(), 100000, 1e-13);
  EXPECT_TRUE(r.converged);
  EXPECT_LT((r.c - sub.fixed_point(a + b * truth)).norm(), 1e-6);
  EXPECT_LT((r.c - truth).norm(), 0.05);
}

TEST(LandmarkSubspace, RefusesTooFewFeatureVectors) {
  EXPECT_NE(message_of([] {
              LandmarkSubspace(Eigen::MatrixXd::Ones(5, 1), 2);
            }).find("at least 2 feature vectors"),
            std::string::npos);
}

PositionEstimate at(double x, double y, double sigma) {
  PositionEstimate e;
  e.position = {x, y};
  e.covariance = sigma * sigma * Eigen::Matrix2d::Identity();
  return e;
}

TEST(OutlierRejection, KeepsTheClusterAroundTheMedianAndDropsFarEstimates) {
  const std::vector<PositionEstimate> es = {at(1.0, 1.0, 0.1),    at(1.05, 0.97, 0.1),
                                            at(0.96, 1.02, 0.12), at(2.5, 0.2, 0.1),
                                            at(1.02, 1.1, 0.09),  at(-1.0, 3.0, 0.5)};
  const auto keep = reject_outliers(es, 2.0);
  EXPECT_EQ(keep, (std::vector<bool>{true, true, true, false, true, false}));
  // The user's scale decides: a tiny ellipse keeps only what is at the median.
  const auto strict = reject_outliers(es, 0.05);
  EXPECT_LT(std::count(strict.begin(), strict.end(), true), 3);
  EXPECT_TRUE(reject_outliers({}, 2.0).empty());
}

// Sim and Dudek VII's moved chair: estimates from a moved object inside the median ellipse, one
// of them with a tight error model; the merge of all would follow the tight one.
TEST(ConsistencyTest, DropsATightEstimateThatDisagreesWithTheRest) {
  const std::vector<PositionEstimate> es = {
      at(1.0, 1.0, 0.15),  at(1.08, 0.95, 0.2), at(0.93, 1.04, 0.15), at(1.03, 1.1, 0.2),
      at(0.97, 0.92, 0.2), at(0.75, 0.8, 0.03), at(0.7, 0.76, 0.3)};
  std::vector<bool> keep = reject_outliers(es, 2.0);
  ASSERT_EQ(std::count(keep.begin(), keep.end(), true), 7) << "the moved ones are inside";
  const auto before = merge_estimates(es, keep);
  ASSERT_TRUE(before.has_value());
  EXPECT_GT((before->position - Eigen::Vector2d(1.0, 1.0)).norm(), 0.2);  // pulled to it
  EXPECT_EQ(reject_inconsistent(es, keep, 3.0), 1);
  // The loose one agrees within its covariance and stays; it weighs little.
  EXPECT_EQ(keep, (std::vector<bool>{true, true, true, true, true, false, true}));
  const auto after = merge_estimates(es, keep);
  EXPECT_LT((after->position - Eigen::Vector2d(1.0, 1.0)).norm(), 0.05);
  // Consistent estimates lose nothing; two are always kept; the flags must fit.
  std::vector<bool> all(5, true);
  const std::vector<PositionEstimate> fine(es.begin(), es.begin() + 5);
  EXPECT_EQ(reject_inconsistent(fine, all, 3.0), 0);
  const std::vector<PositionEstimate> two = {at(0.0, 0.0, 0.01), at(5.0, 0.0, 0.01)};
  std::vector<bool> both(2, true);
  EXPECT_EQ(reject_inconsistent(two, both, 3.0), 0);
  std::vector<bool> short_flags(3, true);
  EXPECT_NE(message_of([&] {
              reject_inconsistent(es, short_flags, 3.0);
            }).find("7 estimates with 3 flags"),
            std::string::npos);
}

TEST(KalmanMerge, WeightsByInformationAndShrinksTheCovariance) {
  const std::vector<PositionEstimate> es = {at(0.0, 0.0, 0.1), at(1.0, 0.0, 0.2),
                                            at(9.0, 9.0, 0.01)};
  const auto m = merge_estimates(es, {true, true, false});
  ASSERT_TRUE(m.has_value());
  // Weights 1/0.01 and 1/0.04: x = 25 / 125 = 0.2.
  EXPECT_NEAR(m->position.x(), 0.2, 1e-12);
  EXPECT_NEAR(m->position.y(), 0.0, 1e-12);
  EXPECT_NEAR(m->covariance(0, 0), 1.0 / 125.0, 1e-12);
  EXPECT_LT(m->covariance(0, 0), 0.01);
  // The two-estimate Smith-Cheeseman merge: K = C1 (C1 + C2)^-1.
  const Eigen::Matrix2d c1 = es[0].covariance, c2 = es[1].covariance;
  const Eigen::Matrix2d k = c1 * (c1 + c2).inverse();
  EXPECT_LT((m->position - (es[0].position + k * (es[1].position - es[0].position))).norm(), 1e-12);
  EXPECT_FALSE(merge_estimates(es, {false, false, false}).has_value());
  EXPECT_NE(message_of([&] { merge_estimates(es, {true}); }).find("3 estimates with 1 flags"),
            std::string::npos);
}

// A synthetic world: a wide textured panorama seen through a window that shifts with x and
// scales... kept simple: image content shifts by 60 px per metre in x and 40 px per metre in y.
cv::Mat view_from(const cv::Mat& panorama, const Eigen::Vector2d& c) {
  const int ox = 200 + static_cast<int>(std::lround(60.0 * c.x()));
  const int oy = 150 + static_cast<int>(std::lround(40.0 * c.y()));
  return panorama(cv::Rect(ox, oy, 320, 240)).clone();
}

cv::Mat textured_panorama() {
  cv::Mat pano(600, 800, CV_8UC1, cv::Scalar(120));
  std::mt19937 rng(21);
  std::uniform_int_distribution<int> px(20, 780), py(20, 580), grey(0, 255);
  for (int i = 0; i < 60; ++i) {
    const cv::Point c(px(rng), py(rng));
    cv::Mat tex = noise_image(9, 9, static_cast<unsigned>(i + 100));
    cv::resize(tex, tex, {18, 18}, 0, 0, cv::INTER_NEAREST);
    const cv::Rect r(c.x - 9, c.y - 9, 18, 18);
    if ((r & cv::Rect(0, 0, 800, 600)) == r) tex.copyTo(pano(r));
  }
  return pano;
}

VisualMapParams small_params() {
  VisualMapParams p;
  p.patch_px = 15;
  p.search_px = 3;
  p.attention.window_px = 15;
  p.attention.suppression_px = 8;
  p.attention.border_px = 10;
  p.attention.max_candidates = 25;
  p.pca_dims = 15;
  p.min_observations = 5;
  p.match_threshold = 0.6;
  return p;
}

TEST(VisualMap, LocalizesWithoutAPriorWhereTheImageShiftsWithPosition) {
  const cv::Mat pano = textured_panorama();
  std::vector<TrainingImage> training;
  for (int i = 0; i <= 6; ++i) {
    for (int j = 0; j <= 6; ++j) {
      const Eigen::Vector2d c(-0.6 + 0.2 * i, -0.6 + 0.2 * j);
      training.push_back({view_from(pano, c), c});
    }
  }
  VisualMap map(training, small_params());
  EXPECT_EQ(map.stats().bootstrap_image, 24);  // the centre of the grid
  EXPECT_GT(map.stats().landmarks, 5);
  double sum = 0.0;
  const std::vector<Eigen::Vector2d> tests = {
      {0.13, -0.27}, {-0.41, 0.35}, {0.5, 0.05}, {-0.05, 0.48}, {0.31, 0.31}};
  for (const Eigen::Vector2d& t : tests) {
    const Localization loc = map.localize(view_from(pano, t));
    ASSERT_TRUE(loc.estimate.has_value()) << t.transpose();
    EXPECT_GT(loc.inliers, 2);
    EXPECT_TRUE(std::isfinite(loc.consistency));
    sum += (loc.estimate->position - t).norm();
  }
  // Half the grid spacing on average (the image shift is exactly linear here).
  EXPECT_LT(sum / static_cast<double>(tests.size()), 0.1);
}

// The refinement (VisualMapParams::refine_radius_m): each matched landmark's image position as
// a plane over its training observations near the merge, the position solved by least squares.
// The image shift is linear here, so the planes (and the paper's one linear model per landmark)
// are exact but for the views' pixel rounding (1/60 m in x, 1/40 m in y): the refined position
// stays within that of the merge. A block of the panorama moved by 40 px in the test views (an
// object moved since training) is left out by the plane gate.
TEST(VisualMap, RefinementBeatsTheMergeAndLeavesOutAMovedBlock) {
  const cv::Mat pano = textured_panorama();
  std::vector<TrainingImage> training;
  for (int i = 0; i <= 6; ++i) {
    for (int j = 0; j <= 6; ++j) {
      const Eigen::Vector2d c(-0.6 + 0.2 * i, -0.6 + 0.2 * j);
      training.push_back({view_from(pano, c), c});
    }
  }
  VisualMapParams off = small_params();
  off.refine_radius_m = 0.0;
  VisualMap paper(training, off);
  VisualMap map(training, small_params());
  cv::Mat moved_pano = pano.clone();
  const cv::Rect block(330, 250, 140, 100);  // in view from every test position below
  pano(block).copyTo(moved_pano(block + cv::Point(40, 0)));
  const std::vector<Eigen::Vector2d> tests = {{0.13, -0.27}, {-0.41, 0.35}, {0.5, 0.05},
                                              {-0.05, 0.48}, {0.31, 0.31},  {-0.22, -0.13}};
  double merged = 0.0, refined = 0.0, moved = 0.0;
  int left_out = 0;
  for (const Eigen::Vector2d& t : tests) {
    const Localization a = paper.localize(view_from(pano, t));
    const Localization b = map.localize(view_from(pano, t));
    ASSERT_TRUE(a.estimate && b.estimate && b.merged) << t.transpose();
    EXPECT_FALSE(a.refined);
    EXPECT_TRUE(b.refined) << t.transpose();
    EXPECT_EQ(a.estimate->position, b.merged->position);
    EXPECT_EQ(b.estimate->covariance, b.merged->covariance);
    merged += (a.estimate->position - t).norm();
    refined += (b.estimate->position - t).norm();
    const Localization m = map.localize(view_from(moved_pano, t));
    ASSERT_TRUE(m.estimate && m.refined) << t.transpose();
    moved += (m.estimate->position - t).norm();
    left_out += static_cast<int>(m.matches.size()) - m.refined_landmarks;
  }
  const double n = static_cast<double>(tests.size());
  EXPECT_LT(refined / n, 0.02);
  EXPECT_LT(refined / n, merged / n + 1.0 / 60.0);
  EXPECT_LT(moved / n, 0.02);
  EXPECT_GT(left_out, static_cast<int>(tests.size()));  // the moved block's landmarks
}

// The localization's encoding (correlations of the search region with U, in single precision)
// is the training's (U^T of each unit-length patch): the bootstrap image localized finds the
// landmarks it founded at their own pixels, at a distance of rounding only.
TEST(VisualMap, LocalizationEncodesAsTrainingDid) {
  const cv::Mat pano = textured_panorama();
  std::vector<TrainingImage> training;
  for (int i = 0; i <= 6; ++i) {
    for (int j = 0; j <= 6; ++j) {
      const Eigen::Vector2d c(-0.6 + 0.2 * i, -0.6 + 0.2 * j);
      training.push_back({view_from(pano, c), c});
    }
  }
  VisualMap map(training, small_params());
  const TrainingImage& boot = training[static_cast<size_t>(map.stats().bootstrap_image)];
  const Localization loc = map.localize(boot.grey);
  int founded = 0;
  for (const LandmarkMatch& m : loc.matches) {
    const TrackedObservation& first =
        map.landmarks()[static_cast<size_t>(m.landmark)].observations.front();
    if ((first.position - boot.position).norm() > 1e-12) continue;  // founded elsewhere
    ++founded;
    EXPECT_LT(m.distance, 1e-3) << "landmark " << m.landmark;
    EXPECT_EQ(m.image_px, first.image_px) << "landmark " << m.landmark;
  }
  EXPECT_GT(founded, 3);
}

TEST(VisualMap, RefusesBadTrainingSetsAndImages) {
  const cv::Mat pano = textured_panorama();
  std::vector<TrainingImage> two = {{view_from(pano, {0, 0}), {0, 0}},
                                    {view_from(pano, {0.2, 0}), {0.2, 0}}};
  EXPECT_NE(message_of([&] { VisualMap(two, small_params()); }).find("2 training images"),
            std::string::npos);
  auto three = two;
  three.push_back({cv::Mat(100, 100, CV_8UC1, cv::Scalar(0)), {0.4, 0}});
  EXPECT_NE(message_of([&] {
              VisualMap(three, small_params());
            }).find("training image 2 is 100x100, expected 320x240"),
            std::string::npos);
  three[2] = {view_from(pano, {0.4, 0}), {std::nan(""), 0}};
  EXPECT_NE(message_of([&] { VisualMap(three, small_params()); }).find("non-finite position"),
            std::string::npos);
  std::vector<TrainingImage> flat(3, {cv::Mat(240, 320, CV_8UC1, cv::Scalar(50)), {0, 0}});
  flat[1].position = {1, 0};
  flat[2].position = {2, 0};
  EXPECT_NE(message_of([&] { VisualMap(flat, small_params()); }).find("textureless"),
            std::string::npos);
  VisualMapParams bad = small_params();
  bad.attention.border_px = 3;
  EXPECT_NE(message_of([&] { VisualMap(two, bad); }).find("attention.border_px"),
            std::string::npos);
  bad = small_params();
  bad.patch_px = 14;
  EXPECT_NE(message_of([&] { bad.validate(); }).find("patch_px = 14"), std::string::npos);
  bad = small_params();
  bad.consistency_sigma = -1.0;
  EXPECT_NE(message_of([&] { bad.validate(); }).find("consistency_sigma = -1"), std::string::npos);
  three[2].position = {0.4, 0};
  VisualMap map(three, small_params());
  EXPECT_NE(message_of([&] { map.localize(cv::Mat(240, 321, CV_8UC1)); }).find("321x240"),
            std::string::npos);
}

}  // namespace
}  // namespace scooter::estimation
