// The whole system under a degraded camera (drops, jitter, the rendered camera): the point of these is
// that the loop keeps up in real time, so they run in the release stage only (label release-only).
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <cmath>

#include "jetswarm/sim/simulator.hpp"
#include "system.hpp"

using namespace jetswarm;
using namespace jetswarm::test;

TEST_CASE("30 % of the camera frames dropped and 100 ms of jitter: no collision, formation within 3 cm") {
  System sys({"--drop", "0.3", "--jitter", "0.1"});
  sys.start_mission();
  sys.pump(45.0);  // the leader reaches the goal in about 40 s at 0.12 m/s
  const sim::Scenario sc = sim::load_scenario(kScenario);
  const auto samples = sim::samples_from_bus(sc, sys.records());
  REQUIRE(samples.size() > 100);
  const sim::Metrics m = sim::compute_metrics(sc, samples);
  MESSAGE("formation max " << *m.formation_max_error_m << " m, rms " << *m.formation_rms_error_m << " m");
  CHECK(m.collisions == 0);
  CHECK(m.min_obstacle_clearance_m > 0.0);
  REQUIRE(m.formation_max_error_m.has_value());
  CHECK(*m.formation_max_error_m < 0.03);
}

#ifdef JETSWARM_WITH_RENDER
TEST_CASE("--render: frames drawn and detected by the vision pipeline close the loop to the wheels") {
  System sys({"--render"});
  sys.start_mission();
  sys.pump(12.0);
  for (int id : {1, 2, 3}) {
    CAPTURE(id);
    REQUIRE(sys.state(id).has_value());
    CHECK(sys.state(id)->mode != bus::Mode::stale);
    CHECK(moving(sys.state(id)));
    CHECK(sys.state(id)->pose_age_s < 0.4);
  }
  // The followers hold their places on poses that came through the camera model and the detector.
  sim::Scenario sc = sim::load_scenario(kScenario);
  sc.scoring.start_s = 6.0;  // a short run: score from when the formation has formed
  const sim::Metrics m = sim::compute_metrics(sc, sim::samples_from_bus(sc, sys.records()));
  CHECK(m.collisions == 0);
  REQUIRE(m.formation_rms_error_m.has_value());
  MESSAGE("formation rms through the rendered camera: " << *m.formation_rms_error_m << " m");
  CHECK(*m.formation_rms_error_m < 0.05);
}
#endif

// When the leader first moves (the bus recording starts before the operator's commands arrive).
double first_moving_s(const std::vector<sim::Sample>& samples) {
  for (const auto& smp : samples)
    if (!smp.leader_speed_mps.empty() && smp.leader_speed_mps[0] > 0.01) return smp.t_s;
  return 0.0;
}

TEST_CASE("one floor: the demo scenario through the real processes matches swarm-sim run within 10 %") {
  const sim::Scenario sc = sim::load_scenario(kScenario);
  const sim::Result in_process = sim::Simulator(sc).run();
  System sys;
  sys.start_mission();
  sys.pump(45.0);  // the leader reaches the goal in about 40 s at 0.12 m/s
  const auto bus_samples = sim::samples_from_bus(sc, sys.records());
  const sim::Metrics over_bus = sim::compute_metrics(sc, bus_samples);
  const sim::Metrics& local = in_process.metrics;
  REQUIRE(local.time_to_goal_s.has_value());
  REQUIRE(over_bus.time_to_goal_s.has_value());
  REQUIRE(local.formation_rms_moving_error_m.has_value());
  REQUIRE(over_bus.formation_rms_moving_error_m.has_value());
  const double drive_local_s = *local.time_to_goal_s - first_moving_s(in_process.samples);
  const double drive_bus_s = *over_bus.time_to_goal_s - first_moving_s(bus_samples);
  const double rms_local_m = *local.formation_rms_moving_error_m;
  const double rms_bus_m = *over_bus.formation_rms_moving_error_m;
  MESSAGE("start to goal " << drive_local_s << " s in process, " << drive_bus_s << " s over the bus; moving "
                           << "formation rms " << rms_local_m << " / " << rms_bus_m << " m; final goal error "
                           << *local.final_goal_error_m << " / " << *over_bus.final_goal_error_m << " m");
  // 10 %: the same floor, camera and robots; what differs is the real processes' timing (their control
  // phases, the bus's delivery). The formation figure gets 1 mm beside it: both runs draw the camera
  // noise (5 mm sigma) from the same seed but at other moments, and the RMS is a few mm.
  CHECK(std::abs(drive_bus_s - drive_local_s) <= 0.10 * drive_local_s);
  CHECK(std::abs(rms_bus_m - rms_local_m) <= 0.10 * rms_local_m + 0.001);
  CHECK(over_bus.collisions == local.collisions);
}
