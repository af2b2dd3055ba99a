// The exploration worker (app/explore_worker.hpp): the hand-over of jobs and answers between
// the loop and its thread, sessions that drop stale answers, the prediction from the
// odometry's motion over an action, and the plan with its safety check.
#include "app/explore_worker.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <thread>

#include "app/daemon_options.hpp"
#include "config/loader.hpp"

namespace scooter::app {
namespace {

using Request = ExploreWorker::Job::Request;

ExploreOptions options() {
  config::ConfigSources sources;
  return daemon_options(config::load_config(sources)).explore;
}

// A textured image (edges for the attention operator).
cv::Mat texture(int w, int h, int seed) {
  cv::Mat m(h, w, CV_8UC1);
  cv::RNG rng(seed);
  rng.fill(m, cv::RNG::UNIFORM, 0, 255);
  cv::GaussianBlur(m, m, cv::Size(9, 9), 2.0);
  return m;
}

// Polls for the answer (the worker runs on its own thread).
bool wait_answer(ExploreWorker& w, ExploreWorker::Answer& a) {
  for (int i = 0; i < 20000; ++i) {
    if (w.try_take(a)) return true;
    std::this_thread::sleep_for(std::chrono::microseconds(500));
  }
  return false;
}

estimation::PoseEstimate start_pose() {
  estimation::PoseEstimate p;
  p.mean = Eigen::Vector3d(1.0, 2.0, 0.0);
  p.covariance = Eigen::Vector3d(1e-6, 1e-6, 1e-6).asDiagonal();
  return p;
}

TEST(ExploreWorker, FirstImageAtTheStartThenAPlanForThePolicy) {
  const ExploreOptions o = options();
  ExploreWorker w(o);
  w.begin_session();
  ExploreWorker::Job* job = w.job();
  ASSERT_NE(job, nullptr);
  job->reset = true;
  job->policy = planning::ExplorationPolicy::kConcentric;
  job->start = start_pose();
  job->image = job->first_image = true;
  texture(o.width_px, o.height_px, 1).copyTo(job->grey);
  job->request = Request::kPlan;
  w.post();
  ExploreWorker::Answer a;
  ASSERT_TRUE(wait_answer(w, a));
  EXPECT_FALSE(w.busy());
  EXPECT_EQ(a.images, 1);
  ASSERT_TRUE(a.pose_valid);
  EXPECT_NEAR((a.pose.mean - start_pose().mean).norm(), 0.0, 1e-12);
  // Concentric's first target is a step away: either a rotation to face it (planned and
  // checked) or a forward translation, which asks for a look ahead first.
  if (a.needs_look) {
    EXPECT_FALSE(a.planned);
    job = w.job();
    ASSERT_NE(job, nullptr);
    job->request = Request::kCheck;
    w.post();
    ASSERT_TRUE(wait_answer(w, a));
  }
  ASSERT_TRUE(a.planned);
  EXPECT_TRUE(a.check.safe);  // no obstacle point seen
  EXPECT_TRUE(a.moves_ok);
  EXPECT_GE(a.moves.count, 1);
}

TEST(ExploreWorker, PredictsFromTheOdometrysMotionWithTheActionsNoise) {
  const ExploreOptions o = options();
  ExploreWorker w(o);
  w.begin_session();
  ExploreWorker::Job* job = w.job();
  ASSERT_NE(job, nullptr);
  job->reset = true;
  job->start = start_pose();
  w.post();
  ExploreWorker::Answer a;
  ASSERT_TRUE(wait_answer(w, a));
  // The odometry (in its own frame, rotated by 90 deg) moved 0.4 m straight ahead: the filter,
  // at heading 0, moves 0.4 m along x.
  job = w.job();
  ASSERT_NE(job, nullptr);
  job->moved = true;
  job->action.kind = planning::ExplorationAction::Kind::kTranslate;
  job->action.translate_m = 0.4;
  job->odom_before = Eigen::Vector3d(5.0, 5.0, M_PI / 2);
  job->odom_after = Eigen::Vector3d(5.0, 5.4, M_PI / 2);
  w.post();
  ASSERT_TRUE(wait_answer(w, a));
  EXPECT_NEAR(a.pose.mean.x(), 1.4, 1e-9);
  EXPECT_NEAR(a.pose.mean.y(), 2.0, 1e-9);
  EXPECT_NEAR(a.pose.mean.z(), 0.0, 1e-9);
  EXPECT_NEAR(a.pose.covariance(0, 0), 1e-6 + std::pow(o.translation_noise * 0.4, 2), 1e-9);
  // The heading's variance swings the 0.4 m into y (the composition's Jacobian).
  EXPECT_NEAR(a.pose.covariance(1, 1), 1e-6 + 0.4 * 0.4 * 1e-6, 1e-12);
  EXPECT_NEAR(a.pose.covariance(1, 2), 0.4 * 1e-6, 1e-12);
}

TEST(ExploreWorker, AnAnswerOfAnOldSessionIsDropped) {
  const ExploreOptions o = options();
  ExploreWorker w(o);
  w.begin_session();
  ExploreWorker::Job* job = w.job();
  ASSERT_NE(job, nullptr);
  job->reset = true;
  job->start = start_pose();
  job->image = job->first_image = true;
  texture(o.width_px, o.height_px, 2).copyTo(job->grey);
  w.post();
  w.begin_session();  // the exploration ended meanwhile
  ExploreWorker::Answer a;
  for (int i = 0; i < 2000 && w.busy(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ASSERT_FALSE(w.busy());
  EXPECT_FALSE(w.try_take(a));
  EXPECT_NE(w.job(), nullptr);  // the slot is the loop's again
}

TEST(ExploreStop, EveryReasonHasANameAndAMessage) {
  for (const ExploreStop s : {ExploreStop::kImages, ExploreStop::kUnsafe, ExploreStop::kSteps,
                              ExploreStop::kStopped, ExploreStop::kFault, ExploreStop::kSteering}) {
    EXPECT_STRNE(to_string(s), "none");
    EXPECT_GT(std::string(explore_stop_message(s)).size(), 10u);
  }
  EXPECT_STREQ(to_string(ExploreStop::kImages), "images");
  EXPECT_STREQ(to_string(ExploreStop::kStopped), "stopped");
}

}  // namespace
}  // namespace scooter::app
