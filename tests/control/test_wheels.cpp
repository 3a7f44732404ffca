#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <vector>

#include "jetswarm/control/robot.hpp"
#include "jetswarm/control/wheels.hpp"

using namespace jetswarm;
using namespace jetswarm::control;

TEST_CASE("wheel mapping: V_L = v - w r, V_R = v + w r below the limit") {
  const WheelCommand w = to_wheels({0.2, 1.0}, 0.06, 0.5);
  CHECK(w.left_mps == doctest::Approx(0.14));
  CHECK(w.right_mps == doctest::Approx(0.26));
  CHECK_FALSE(w.saturated);
  CHECK(w.applied.v_mps == doctest::Approx(0.2));
  CHECK(w.applied.w_radps == doctest::Approx(1.0));
}

TEST_CASE("saturation scales both wheels and keeps the curvature") {
  const WheelCommand w = to_wheels({0.6, 4.0}, 0.06, 0.5);  // right wheel would be 0.84 m/s
  CHECK(w.saturated);
  CHECK(std::max(std::abs(w.left_mps), std::abs(w.right_mps)) == doctest::Approx(0.5));
  CHECK(w.applied.w_radps / w.applied.v_mps == doctest::Approx(4.0 / 0.6));
}

TEST_CASE("non-finite commands stop the wheels") {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const WheelCommand w = to_wheels({nan, 1.0}, 0.06, 0.5);
  CHECK(w.left_mps == 0.0);
  CHECK(w.right_mps == 0.0);
}

TEST_CASE("a wheel asked less than the drive's stop is zero, and applied is what the wheels then perform") {
  // Issue 31: a 30-robot wedge's leader turning in place asked +-2.9 mm/s, the drive sent exact zero (below
  // 5 mm/s), and the state published the turn: the followers fed forward a turn that never happened.
  const WheelCommand in_place = drop_below_stop(to_wheels({0.0, 0.048}, 0.06, 0.5), 0.005, 0.06);
  CHECK(in_place.left_mps == 0.0);
  CHECK(in_place.right_mps == 0.0);
  CHECK(in_place.applied.v_mps == 0.0);
  CHECK(in_place.applied.w_radps == 0.0);
  // One wheel below: the robot pivots on the stopped wheel, and that is what is published.
  const WheelCommand pivot = drop_below_stop(to_wheels({0.05, 0.8}, 0.06, 0.5), 0.005, 0.06);  // left 2 mm/s
  CHECK(pivot.left_mps == 0.0);
  CHECK(pivot.right_mps == doctest::Approx(0.098));
  CHECK(pivot.applied.v_mps == doctest::Approx(0.049));
  CHECK(pivot.applied.w_radps == doctest::Approx(0.098 / 0.12));
  // Both at or above the stop: unchanged, to the last bit.
  const WheelCommand driving = to_wheels({0.2, 1.0}, 0.06, 0.5);
  const WheelCommand kept = drop_below_stop(driving, 0.005, 0.06);
  CHECK(kept.applied.v_mps == driving.applied.v_mps);
  CHECK(kept.applied.w_radps == driving.applied.w_radps);
}

namespace {
// A robot whose wheels differ by `delta` (left 1 + delta, right 1 - delta, as the noisy scenarios' +-10 %),
// driven by RobotController toward a far goal, seen by a 30 Hz camera with 60 ms latency and noise.
struct BiasedRun {
  double beta_true;
  double beta_estimate;
  double published_w_mean;  // the yaw rate the state says the robot performs (last half)
  double true_w_mean;       // the yaw rate it performs
};
BiasedRun drive_biased(double delta, double gain_per_s, unsigned seed) {
  RobotParams p;
  p.wheel_bias.gain_per_s = gain_per_s;
  RobotController c(1, p, LeaderParams{}, FormationGains{});
  c.set_leader_task(GoalTask{{50.0, 0.0}, 0.08}, 0.0);
  std::mt19937 rng(seed);
  std::normal_distribution<double> xy(0.0, 0.005);
  std::normal_distribution<double> th(0.0, 0.5 * kPi / 180.0);
  Pose2 truth{0.0, 0.0, 0.0};
  std::vector<PoseStamped> in_flight;
  std::optional<PoseStamped> latest;
  Twist performed{};
  double pub_sum = 0.0;
  double true_sum = 0.0;
  int count = 0;
  const double dt = 0.005;
  for (int k = 0; k < static_cast<int>(60.0 / dt); ++k) {
    const double t = k * dt;
    if (k % static_cast<int>(1.0 / 30.0 / dt) == 0)
      in_flight.push_back({{truth.x_m + xy(rng), truth.y_m + xy(rng), wrap_angle(truth.heading_rad + th(rng))}, t});
    while (!in_flight.empty() && in_flight.front().capture_time_s + 0.06 <= t + 1e-12) {
      latest = in_flight.front();
      in_flight.erase(in_flight.begin());
    }
    if (k % 4 == 0) {  // 50 Hz control
      RobotInput in;
      in.time_s = t;
      in.self = latest;
      const RobotOutput out = c.step(in);
      performed =
          from_wheels((1.0 + delta) * out.wheels.left_mps, (1.0 - delta) * out.wheels.right_mps, p.half_separation_m);
      if (t > 30.0) {
        pub_sum += out.wheels.applied.w_radps;
        true_sum += performed.w_radps;
        ++count;
      }
    }
    truth = integrate_unicycle(truth, performed, dt);
  }
  return {-2.0 * delta / (2.0 * p.half_separation_m), c.wheel_bias().bias_radpm(), pub_sum / count, true_sum / count};
}
}  // namespace

TEST_CASE("wheel-bias estimate learns a 10 percent left-right difference under camera noise and latency") {
  for (const unsigned seed : {1U, 2U, 3U}) {
    const BiasedRun r = drive_biased(0.1, 0.2, seed);
    INFO("seed " << seed << ": beta " << r.beta_true << " estimated " << r.beta_estimate);
    // beta = (g_R - g_L) / (2 r) = -1.67 rad/m: within 10 % after 60 s.
    CHECK(r.beta_estimate == doctest::Approx(r.beta_true).epsilon(0.1));
    // What the robot publishes is what it performs (followers feed it forward): the old code published
    // the commanded 0.13 rad/s while the body went straight.
    CHECK(std::abs(r.published_w_mean - r.true_w_mean) < 0.01);
  }
}

TEST_CASE("wheel-bias estimate off publishes the command, and equal wheels leave the estimate near zero") {
  const BiasedRun off = drive_biased(0.1, 0.0, 1);
  CHECK(off.beta_estimate == 0.0);
  CHECK(std::abs(off.published_w_mean - off.true_w_mean) > 0.1);  // the fault the estimate removes
  const BiasedRun even = drive_biased(0.0, 0.2, 1);
  CHECK(std::abs(even.beta_estimate) < 0.1);
}

TEST_CASE("wheel-bias estimate skips windows in place and outliers, and stays inside its bound") {
  WheelBiasEstimator e(WheelBiasParams{}, 0.06);
  // Turning in place: heading changes, no travel: nothing to learn.
  for (int k = 0; k < 100; ++k) e.observe(k / 30.0, wrap_angle(0.5 * k / 30.0), 0.0, 0.5 * k / 30.0 + 0.01 * k);
  CHECK(e.bias_radpm() == 0.0);
  CHECK(e.updates() == 0);
  // A camera that reports heading jumps of 1 rad while driving: outliers, skipped.
  WheelBiasEstimator j(WheelBiasParams{}, 0.06);
  for (int k = 0; k < 100; ++k) j.observe(k / 30.0, k % 2 == 0 ? 0.0 : 1.0, 0.1 * k / 30.0, 0.0);
  CHECK(j.outliers() > 0);
  // A robot held by a wall (travel believed, heading turning fast): the estimate saturates at its bound.
  WheelBiasEstimator h(WheelBiasParams{}, 0.06);
  for (int k = 0; k < 3000; ++k) h.observe(k / 30.0, wrap_angle(0.19 * k / 30.0), 0.01 * k / 30.0, 0.0);
  CHECK(std::abs(h.bias_radpm()) <= 0.3 / 0.06 + 1e-9);
  // A non-finite heading is not learnt from: the estimate stays a number.
  WheelBiasEstimator q(WheelBiasParams{}, 0.06);
  for (int k = 0; k < 100; ++k)
    q.observe(k / 30.0, k == 40 ? std::numeric_limits<double>::quiet_NaN() : 0.01 * k / 30.0, 0.1 * k / 30.0, 0.0);
  CHECK(std::isfinite(q.bias_radpm()));
  CHECK(q.updates() > 0);
}
