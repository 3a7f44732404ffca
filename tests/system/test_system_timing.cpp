// The whole system under a degraded camera (drops, jitter, the rendered camera): the point of these is
// that the loop keeps up in real time, so they run in the release stage only (label release-only).
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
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
