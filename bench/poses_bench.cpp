// A robot's cost of one `poses` message at 3, 30 and 100 robots: decoding all of it into vectors and
// taking every entry in (RobotApp::on_message with decode<Poses>, before issue 15) against reading in
// place only the entries it uses (PosesView, RobotApp::on_poses: its own, its formation's, those within
// reach). The robots stand in groups of up to 25 (5 x 5 grids of 0.3 m, 6 m apart, as
// scenarios/demo_100.toml); the robot measured is the middle of the first group, in its formation.
#include <benchmark/benchmark.h>

#include "jetswarm/bus/messages.hpp"
#include "jetswarm/fw/robot_app.hpp"
#include "jetswarm/log.hpp"

using namespace jetswarm;

namespace {

bus::Buffer poses_of(int n, double t) {
  bus::Poses p;
  p.frame_seq = 1;
  p.capture_time_s = t;
  for (int id = 1; id <= n; ++id) {
    const int g = (id - 1) / 25, k = (id - 1) % 25;
    bus::RobotPose r;
    r.id = static_cast<std::uint16_t>(id);
    r.x_m = -0.3 * (k / 5);
    r.y_m = 6.0 * g - 0.3 * (k % 5);
    r.quality = 1.0;
    p.robots.push_back(r);
  }
  return bus::encode(p);
}

void quiet_logs() {
  static const bool once = setup_logging("bench_control", "warn");  // the formation's info line, once
  (void)once;
}

fw::RobotApp robot_in_group(int n) {
  fw::RobotAppConfig cfg;
  cfg.id = std::min(n, 13);
  fw::RobotApp app(cfg);
  bus::FormationCmd f;
  f.seq = 1;
  f.leader_id = 1;
  f.preset = "grid";
  f.spacing_m = 0.3;
  f.group = "a";
  for (int m = 2; m <= std::min(n, 25); ++m) f.members.push_back(static_cast<std::uint16_t>(m));
  app.on_message(f, 0.0);
  return app;
}

void BM_Poses_DecodeAll(benchmark::State& state) {
  quiet_logs();
  const int n = static_cast<int>(state.range(0));
  const auto buf = poses_of(n, 1.0);
  auto app = robot_in_group(n);
  double t = 1.0;
  for (auto _ : state) {
    auto p = bus::decode<bus::Poses>(buf);
    app.on_message(*p, t);
    t += 1e-9;
  }
  state.counters["entries_read"] = n;
}

void BM_Poses_ReadNeeded(benchmark::State& state) {
  quiet_logs();
  const int n = static_cast<int>(state.range(0));
  const auto buf = poses_of(n, 1.0);
  auto app = robot_in_group(n);
  bus::PosesView view;
  double t = 1.0;
  for (auto _ : state) {
    if (!view.assign(buf) || !app.on_poses(view, t)) state.SkipWithError("refused");
    t += 1e-9;
  }
  state.counters["entries_read"] = static_cast<double>(app.poses_read());
}

}  // namespace

BENCHMARK(BM_Poses_DecodeAll)->Arg(3)->Arg(30)->Arg(100);
BENCHMARK(BM_Poses_ReadNeeded)->Arg(3)->Arg(30)->Arg(100);
