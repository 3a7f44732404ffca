// The whole system across processes: faults injected by killing processes and by the e-stop. These
// exercise the real processes' lifetimes, so the sanitizer stage runs them too (alone, label system).
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "system.hpp"

using namespace jetswarm;
using namespace jetswarm::test;

TEST_CASE("e-stop while moving: every wheel at zero within 200 ms, nothing moves until resume") {
  System sys;
  sys.start_mission();
  sys.pump(4.0);
  for (int id : {1, 2, 3}) REQUIRE(moving(sys.state(id)));
  // Published once on a long-open connection (as the dashboard's button does), then confirmed by swarmctl.
  const double t_estop = monotonic_s();
  sys.publish(bus::EstopCmd{static_cast<std::uint64_t>(std::time(nullptr)) * 1000, {0xE1}, {}});
  sys.pump(1.0);
  REQUIRE(sys.ctl({"estop"}));
  sys.pump(1.0);
  double slowest_s = 0.0;
  const auto zeros = sys.first_zero_wheels_after(t_estop);
  for (int id : {1, 2, 3}) {
    CAPTURE(id);
    const double zero = zeros.at(id);
    // 200 ms: the e-stop's requirement (docs/SAFETY.md). The robot's loop runs at 50 Hz and on every
    // message, so 20 ms is typical; the rest is the margin for a loaded 2-core machine.
    CHECK(zero - t_estop < 0.2);
    slowest_s = std::max(slowest_s, zero - t_estop);
    // Once zero, zero: nothing after the stop moves.
    bool after_zero = false;
    for (const auto& w : sys.wheels_after(id, zero)) after_zero = after_zero || w.left_mps != 0.0 || w.right_mps != 0.0;
    CHECK_FALSE(after_zero);
    CHECK(sys.state(id)->mode == bus::Mode::estop);
  }
  std::printf(
      "FAULT_ROW|e-stop published on the bus (3 robots moving)|each robot's control step (exact zero, latched)|%.3f "
      "s\n",
      slowest_s);
  REQUIRE(sys.ctl({"resume"}));
  sys.pump(2.0);
  for (int id : {1, 2, 3}) CHECK(moving(sys.state(id)));

  // swarmctl estop as an operator types it: from the process start to every wheel at zero (wheel stamps).
  const double t_ctl = monotonic_s();
  REQUIRE(sys.ctl({"estop"}));
  sys.pump(0.5);
  double worst = 0.0;
  for (const auto& [id, zero] : sys.first_zero_wheels_after(t_ctl)) worst = std::max(worst, zero - t_ctl);
  MESSAGE("swarmctl estop: every wheel at zero " << worst * 1e3 << " ms after swarmctl started");
  CHECK(worst < 1.0);  // generous: a process start on a loaded machine; the figure goes to docs/SAFETY.md
  std::printf(
      "FAULT_ROW|e-stop from swarmctl (process start to the last wheel at zero, 3 robots)|the robots' "
      "e-stop (cmd/estop, latched)|%.3f s\n",
      worst);
}

TEST_CASE("kill a follower: the others go on, its dependant re-attaches, watch shows it lost, it rejoins") {
  System sys;
  sys.start_mission();
  sys.pump(4.0);
  sys.kill_robot(2);  // robot 3 follows robots 1 and 2 (l-l)
  sys.pump(3.0);
  CHECK(moving(sys.state(1)));
  REQUIRE(sys.state(3).has_value());
  CHECK(sys.state(3)->mode == bus::Mode::formation_fallback);  // re-attached (l-psi) to robot 1
  CHECK(moving(sys.state(3)));
  std::string watch;
  sys.ctl({"watch", "--duration", "2"}, &watch);
  CHECK(watch.find("LOST") != std::string::npos);
  sys.start_robot(2);  // back: it gets formation and goal from the broker's latched state
  // ... but not the latched resume: a restarted robot waits, e-stopped, for an operator's new one.
  for (int i = 0; i < 20 && !(sys.state(2) && sys.state(2)->mode == bus::Mode::estop); ++i) sys.pump(0.5);
  REQUIRE(sys.state(2).has_value());
  CHECK(sys.state(2)->mode == bus::Mode::estop);
  REQUIRE(sys.ctl({"resume"}));
  auto both_in_formation = [&] {
    return sys.state(2) && sys.state(2)->mode == bus::Mode::formation && sys.state(3) &&
           sys.state(3)->mode == bus::Mode::formation;
  };
  for (int i = 0; i < 30 && !both_in_formation(); ++i) sys.pump(0.5);  // generous: a loaded machine
  INFO("robot 2 log:\n" << sys.robot(2).stderr_text());
  INFO("robot 3 log:\n" << sys.robot(3).stderr_text());
  REQUIRE(sys.state(2).has_value());
  CHECK(sys.state(2)->mode == bus::Mode::formation);
  CHECK(sys.state(3)->mode == bus::Mode::formation);
}

TEST_CASE("kill the broker: wheels stop within the stale limit, and restarted, robots resume and a new one joins") {
  System sys;
  sys.start_mission();
  sys.pump(4.0);
  for (int id : {1, 2, 3}) REQUIRE(moving(sys.state(id)));
  sys.kill_robot(3);  // robot 3 will start only after the broker's restart
  const double killed_at = wall_time_of_day();
  sys.kill_broker();
  std::this_thread::sleep_for(1500ms);
  double slowest_s = 0.0;
  for (int id : {1, 2}) {
    CAPTURE(id);
    // The firmware logs each mode change with its wall-clock time: it went stale within the limit
    // (pose_timeout_s 0.4 s) plus 0.3 s for a loaded machine (a frame in flight, the loop's period).
    const auto stale_at = log_time_of(sys.robot(id).stderr_text(), "-> stale");
    REQUIRE(stale_at.has_value());
    CHECK(*stale_at - killed_at < 0.4 + 0.3);
    slowest_s = std::max(slowest_s, *stale_at - killed_at);
  }
  std::printf("FAULT_ROW|broker killed (-9)|each robot's stale-pose stop (pose_timeout_s = 0.4 s)|%.3f s\n", slowest_s);
  sys.restart_broker();
  sys.start_robot(3);
  sys.pump(5.0);
  // Robots 1 and 2 kept their state across the blip and drive on; robot 3 started since: it waits.
  for (int id : {1, 2}) {
    CAPTURE(id);
    REQUIRE(sys.state(id).has_value());
    CHECK(sys.state(id)->mode != bus::Mode::stale);
    CHECK(moving(sys.state(id)));
  }
  REQUIRE(sys.state(3).has_value());
  CHECK(sys.state(3)->mode == bus::Mode::estop);
  REQUIRE(sys.ctl({"resume"}));
  sys.pump(3.0);
  CHECK(moving(sys.state(3)));
  CHECK(sys.state(3)->echoed.formation != 0);  // robot 3 got the formation from the persisted state
  CHECK(sys.state(3)->echoed.goal != 0);
}

TEST_CASE("two groups of three commanded at once: each reaches its own goal, every state shows its group") {
  const std::string scenario = std::string(JETSWARM_SOURCE_DIR) + "/scenarios/system_two_groups.toml";
  System sys({}, scenario, {1, 2, 3, 4, 5, 6});
  // Each group's formation under its name, from the scenario's [[groups]] (red: 1 2 3, blue: 4 5 6).
  std::string out;
  INFO("swarmctl: " << out);
  REQUIRE(sys.ctl({"formation", "--scenario", scenario}, &out));
  CHECK(out.find("confirmed by robot(s): 1 2 3") != std::string::npos);
  CHECK(out.find("confirmed by robot(s): 4 5 6") != std::string::npos);
  REQUIRE(sys.ctl({"resume"}));
  // Both goals at once, from two swarmctl processes: each is confirmed by its own group's robots only.
  auto red = sys.start_ctl({"goal", "1.0", "0.0", "--speed", "0.15", "--group", "red"});
  auto blue = sys.start_ctl({"goal", "1.0", "2.0", "--speed", "0.15", "--group", "blue"});
  std::string red_out;
  std::string blue_out;
  const bool red_ok = System::finish_ctl(*red, &red_out);
  const bool blue_ok = System::finish_ctl(*blue, &blue_out);
  INFO("red: " << red_out << "blue: " << blue_out);
  REQUIRE(red_ok);
  REQUIRE(blue_ok);
  CHECK(red_out.find("confirmed by robot(s): 1 2 3\n") != std::string::npos);
  CHECK(blue_out.find("confirmed by robot(s): 4 5 6\n") != std::string::npos);

  // About 1 m at 0.15 m/s: 7 s of driving; 60 s bounds it on a loaded 2-core machine.
  const auto reached = [&](int id) { return sys.state(id) && sys.state(id)->mode == bus::Mode::goal_reached; };
  for (int i = 0; i < 120 && !(reached(1) && reached(4)); ++i) sys.pump(0.5);
  sys.pump(1.0);
  for (int id = 1; id <= 6; ++id) {
    CAPTURE(id);
    REQUIRE(sys.state(id).has_value());
    CHECK(sys.state(id)->group == std::optional<std::string>(id <= 3 ? "red" : "blue"));
  }
  REQUIRE(reached(1));
  REQUIRE(reached(4));
  // Each leader at its own goal (the goal tolerance plus the camera's noise), not at the other's.
  CHECK(std::hypot(sys.state(1)->pose.x_m - 1.0, sys.state(1)->pose.y_m - 0.0) < 0.1);
  CHECK(std::hypot(sys.state(4)->pose.x_m - 1.0, sys.state(4)->pose.y_m - 2.0) < 0.1);
  // What swarm-sim report reads from a recording of this bus: every robot in its scenario group.
  const auto sc = sim::load_scenario(scenario);
  const auto on_bus = sim::groups_from_bus(sys.records());
  CHECK(on_bus.at(5) == std::optional<std::string>("blue"));
  CHECK(sim::group_mismatches(sc, on_bus).empty());
  // The followers came along: each within a formation's reach (spacing 0.3 m) of its own leader.
  for (int id : {2, 3, 5, 6}) {
    CAPTURE(id);
    const bus::RobotState leader = *sys.state(id <= 3 ? 1 : 4);
    CHECK(std::hypot(sys.state(id)->pose.x_m - leader.pose.x_m, sys.state(id)->pose.y_m - leader.pose.y_m) < 0.6);
  }
}

TEST_CASE(
    "one of two brokers killed -9 while three robots drive: none goes stale, no command is lost, the restarted "
    "one serves its peer's latched state") {
  System sys({}, kScenario, {1, 2, 3}, 2);
  sys.start_mission();
  sys.pump(3.0);
  for (int id : {1, 2, 3}) REQUIRE(moving(sys.state(id)));
  const std::size_t from = sys.all_states().size();
  sys.kill_standby();
  sys.pump(1.0);
  // Sent while one broker is dead: every robot confirms it (swarmctl exits 0 only then).
  CHECK(sys.ctl({"goal", "--scenario", kScenario}));
  sys.pump(2.0);
  sys.restart_standby();
  sys.pump(2.0);
  CHECK(sys.ctl({"goal", "--scenario", kScenario}));
  sys.pump(1.0);
  std::vector<double> ages;
  for (std::size_t i = from; i < sys.all_states().size(); ++i) {
    const auto& s = sys.all_states()[i];
    CHECK_MESSAGE(s.mode != bus::Mode::stale, "robot " << s.id << " stale, pose age " << s.pose_age_s << " s");
    ages.push_back(s.pose_age_s);
  }
  REQUIRE(ages.size() > 100);
  for (int id : {1, 2, 3}) {
    CAPTURE(id);
    CHECK(sys.robot(id).stderr_text().find("-> stale") == std::string::npos);
    CHECK(moving(sys.state(id)));
  }
  const auto from_first = replay_of(sys.broker_backend());
  CHECK(from_first.size() >= 3);  // formation, goal, e-stop
  const auto from_standby = replay_of(sys.standby_backend());
  for (const auto& [key, payload] : from_first) {
    CAPTURE(key.first);
    CAPTURE(key.second);
    const auto it = from_standby.find(key);
    REQUIRE(it != from_standby.end());
    if (key.first == bus::kObstaclesTopic) {  // the world repeats them each second: two reads, two stamps
      const auto mine = bus::decode<bus::Obstacles>(payload).value();
      const auto its = bus::decode<bus::Obstacles>(it->second).value();
      CHECK(its.circles.size() == mine.circles.size());
      continue;
    }
    CHECK(it->second == payload);  // every command of every group, the e-stop included
  }
  std::string keys_first, keys_standby;
  for (const auto& [key, payload] : from_first) keys_first += key.first + "[" + key.second + "] ";
  for (const auto& [key, payload] : from_standby) keys_standby += key.first + "[" + key.second + "] ";
  CHECK_MESSAGE(from_standby.size() == from_first.size(), "first: ", keys_first, " standby: ", keys_standby);
  std::sort(ages.begin(), ages.end());
  const double p99 = ages[ages.size() * 99 / 100];
  std::printf(
      "FAULT_ROW|one of two brokers killed -9 (standby pair, 3 robots driving; restarted with --peer)|nothing: the "
      "robots keep driving on the other broker's copies (no robot stale, commands confirmed); pose age p99|%.3f s\n",
      p99);
}
