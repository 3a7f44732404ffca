// Benchmarks: one control step per robot (the firmware's RobotController::step) and simulator speed.
// Run by scripts/bench; figures go to docs/PERFORMANCE.md.
#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "jetswarm/control/robot.hpp"
#include "jetswarm/sim/simulator.hpp"

using namespace jetswarm;
using namespace jetswarm::control;

namespace {

// A follower step: l-psi (robot 2) or l-l (robot 3) of the paper's triangle, leaders moving.
void follower_step(benchmark::State& state, int id) {
  const std::vector<int> ids{1, 2, 3};
  const Formation f = *formation_preset("triangle", ids, 0.3, 0.05);
  RobotController c(id, RobotParams{}, LeaderParams{}, FormationGains{});
  c.set_formation(f);
  std::vector<NeighbourInput> n{{1, PoseStamped{{0.0, 0.0, 0.2}, 0.0}, {0.1, 0.05}, 0.0},
                                {2, PoseStamped{{-0.2, -0.25, 0.1}, 0.0}, {0.1, 0.0}, 0.0},
                                {3, PoseStamped{{-0.3, 0.05, 0.3}, 0.0}, {0.1, 0.0}, 0.0}};
  RobotInput in;
  in.self = n[static_cast<std::size_t>(id - 1)].pose;
  in.neighbours = n;
  double t = 0.0;
  for (auto _ : state) {
    t += 0.02;
    in.time_s = t;
    in.self->capture_time_s = t - 0.06;  // 60 ms camera latency: prediction runs
    n[0].pose->capture_time_s = n[1].pose->capture_time_s = t - 0.06;
    n[0].state_time_s = n[1].state_time_s = t - 0.02;
    benchmark::DoNotOptimize(c.step(in));
  }
}

void BM_ControlStep_FollowerLPsi(benchmark::State& s) { follower_step(s, 2); }
void BM_ControlStep_FollowerLL(benchmark::State& s) { follower_step(s, 3); }

// A follower in the middle of N robots in view: a formation grid (ceil(sqrt N) columns, 0.3 m spacing),
// every robot heading +x at 0.1 m/s with a 60 ms old pose and a 20 ms old state. The follower keeps
// l-psi 0.3 m behind the robot ahead of it; of the others, those within the filter's cutoff
// (robot_cutoff_m: range_m + D_s + 2 d) constrain it and the rest are far (at 100 robots about half).
void BM_ControlStep_FollowerInGrid(benchmark::State& state) {
  const auto n = static_cast<int>(state.range(0));
  const int cols = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(n))));
  const RobotParams params;
  std::vector<NeighbourInput> robots;
  for (int k = 0; k < n; ++k)
    robots.push_back({k + 1, PoseStamped{{-0.3 * (k % cols), -0.3 * (k / cols), 0.0}, 0.0}, {0.1, 0.0}, 0.0});
  // The follower: the robot nearest the grid's centre that has one ahead of it in its row.
  const double cx = -0.15 * (cols - 1);
  const double cy = -0.15 * ((n - 1) / cols);
  int self = 2;
  double best = 1e9;
  for (const auto& r : robots) {
    const double d2 = std::pow(r.pose->pose.x_m - cx, 2) + std::pow(r.pose->pose.y_m - cy, 2);
    if ((r.id - 1) % cols != 0 && d2 < best) {
      best = d2;
      self = r.id;
    }
  }
  Formation f;
  f.leader_id = self - 1;
  f.followers.push_back({self, LPsiSpec{self - 1, 0.3 - params.offset_d_m, kPi, BearingFrame::Leader}});
  RobotController c(self, params, LeaderParams{}, FormationGains{});
  c.set_formation(f);
  const Vec2 centre = robots[static_cast<std::size_t>(self - 1)].pose->pose.position();
  int in_range = 0;  // about those the filter takes (its cutoff is between offset points)
  for (const auto& r : robots)
    in_range += r.id != self && (r.pose->pose.position() - centre).norm() <= robot_cutoff_m(params.safety);
  RobotInput in;
  in.neighbours = robots;
  double t = 0.0;
  long modified = 0;
  for (auto _ : state) {
    t += 0.02;
    in.time_s = t;
    for (auto& r : robots) {
      r.pose->capture_time_s = t - 0.06;  // 60 ms camera latency: every prediction runs
      r.state_time_s = t - 0.02;
    }
    in.self = robots[static_cast<std::size_t>(self - 1)].pose;
    const RobotOutput out = c.step(in);
    modified += out.safety.modified;
    benchmark::DoNotOptimize(out);
  }
  state.counters["robots"] = n;
  state.counters["in_range"] = in_range;
  state.counters["filter_modified"] = static_cast<double>(modified) / static_cast<double>(state.iterations());
}

// The leader going to a goal past an obstacle, on the limit cycle.
void BM_ControlStep_LeaderLimitCycle(benchmark::State& state) {
  RobotController c(1, RobotParams{}, LeaderParams{}, FormationGains{});
  c.set_leader_task(GoalTask{{3.0, 0.1}, 0.1}, 0.0);
  const std::vector<Circle> obstacles{{{1.5, 0.0}, 0.3}, {{1.7, 0.5}, 0.2}, {{4.0, 2.0}, 0.3}};
  RobotInput in;
  in.obstacles = obstacles;
  in.self = PoseStamped{{0.9, -0.2, 0.3}, 0.0};
  double t = 0.0;
  for (auto _ : state) {
    t += 0.02;
    in.time_s = t;
    in.self->capture_time_s = t - 0.06;
    benchmark::DoNotOptimize(c.step(in));
  }
}

// The safety filter alone, with N neighbours in range (placed around the robot, most constraints
// active), and one obstacle; the nominal command drives into the crowd.
void BM_SafetyFilter(benchmark::State& state) {
  const auto n = static_cast<int>(state.range(0));
  std::vector<Pose2> others;
  for (int k = 0; k < n; ++k) {
    const double a = 2.0 * kPi * k / n;
    const double r = 0.2 + 0.02 * (k % 5);
    others.push_back({r * std::cos(a) + 0.05, r * std::sin(a), a});
  }
  const std::vector<Circle> obstacles{{{0.5, 0.0}, 0.2}};
  SafetyFilter f;
  double t = 0.0;
  for (auto _ : state) {
    t += 0.02;
    benchmark::DoNotOptimize(f.filter({0.0, 0.0, 0.0}, {0.2, 0.5}, others, obstacles, t));
  }
  state.counters["neighbours"] = n;
}

// N robots in a column (each follows the one ahead, l-psi) behind a leader going to a goal;
// 1 kHz physics, 50 Hz control, 60 Hz camera, 10 s simulated per iteration.
void BM_Simulator(benchmark::State& state) {
  const auto n = static_cast<int>(state.range(0));
  sim::Scenario sc;
  sc.duration_s = 10.0;
  sc.groups.resize(1);
  sc.groups[0].leader_id = 1;
  std::vector<int> ids;
  for (int i = 1; i <= n; ++i) {
    sim::RobotSetup r;
    r.id = i;
    r.start = {-0.3 * (i - 1), 0.0, 0.0};
    sc.robots.push_back(r);
    ids.push_back(i);
  }
  sc.groups[0].task = GoalTask{{50.0, 0.0}, 0.1};
  if (n > 1) sc.groups[0].formation = formation_preset("column", ids, 0.3, sc.control.robot.offset_d_m).value();
  sc.camera.noise_xy_m = 0.005;
  sim::RunOptions options;
  options.record = false;
  for (auto _ : state) {
    sim::Simulator simulator(sc);
    benchmark::DoNotOptimize(simulator.run(options));
  }
  // A rate counter divides by the process's CPU time (no UseRealTime()): simulated s per CPU s.
  state.counters["sim_s_per_cpu_s"] =
      benchmark::Counter(sc.duration_s * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["robots"] = n;
}

}  // namespace

BENCHMARK(BM_ControlStep_FollowerLPsi);
BENCHMARK(BM_ControlStep_FollowerLL);
BENCHMARK(BM_ControlStep_FollowerInGrid)->Arg(3)->Arg(30)->Arg(100);
BENCHMARK(BM_ControlStep_LeaderLimitCycle);
BENCHMARK(BM_SafetyFilter)->Arg(3)->Arg(30);
BENCHMARK(BM_Simulator)->Arg(3)->Arg(10)->Arg(30)->Arg(100)->Arg(300)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
