// swarmctl's commands. Each sets the formation, goal, path, parameters or e-stop and returns the exit
// status: it checks the command with the dashboard's rules (jetswarm::checks) before anything is sent
// (a refusal is kExitBadInput, as bad input is), then republishes it until every robot's state echoes
// its seq (kExitOk) or the timeout (kExitFailed, naming the robots that did not). `watch` prints the
// swarm live, `wait_for` waits for a robot's mode.
#pragma once

#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/checks/commands.hpp"
#include "jetswarm/result.hpp"

namespace jetswarm::swarmctl {

struct Options {
  std::string frontend = std::string(bus::kDefaultFrontend);
  std::string backend = std::string(bus::kDefaultBackend);
  std::vector<int> robots;  // to confirm; empty: every robot heard within the first second
  double timeout_s = 5.0;
  checks::Limits limits;  // the dashboard's defaults
};

/// Checks a command against the robots that will receive it (the formation: a preset applies to
/// these robots, and every id in it must be one of them).
using RobotCheck = std::function<checks::Refused(std::span<const int>)>;

/// Publishes `command` (its seq assigned here) until every robot confirms it, or the timeout. The
/// first copy goes out the moment the broker's link is up (the e-stop above all), unless
/// `check_robots` must first see which robots there are. Repeats every 0.5 s, the e-stop every 0.1 s.
/// Without --robots, the robots expected are a formation's members when it names them, else those heard
/// in the first second (for a group's goal, path or params: those whose state shows that group).
int deliver(const Options& o, bus::Message command, const RobotCheck& check_robots = {});

/// A preset (with leader and spacing) for `args.group`, or the formation of every group of a scenario file
/// (each under its name), one after another.
struct FormationArgs {
  std::string preset;
  int leader_id = 1;
  double spacing_m = 0.3;
  std::string scenario;
  std::string group;         // the group it defines ("" = the default group)
  std::vector<int> members;  // a preset's robots besides the leader (a named group's; default: leader alone)
  // "order": the k-th member takes the preset's k-th slot; "nearest": the slots are given out by where
  // the robots stand (the next camera frame), least total squared travel (control::assign_preset_slots).
  std::string assign = "order";
};
int send_formation(const Options& o, const FormationArgs& args);

/// A goal given as x y for `args.group`, or the goal task of every group of a scenario file that has one.
struct GoalArgs {
  std::vector<double> xy_m;
  double speed_mps = 0.12;
  std::string scenario;
  std::string group;  // the group it commands ("" = the default group)
};
int send_goal(const Options& o, const GoalArgs& args);

/// `points`: waypoints as "x,y".
int send_path(const Options& o, const std::vector<std::string>& points, double speed_mps, const std::string& group);
/// `pairs`: "key=value".
int send_params(const Options& o, const std::vector<std::string>& pairs, const std::string& group);
/// swarmctl drive: one robot under the external task (cmd/external, confirmed), then (v, w) streamed as
/// cmd/velocity steps for duration_s at rate_hz, then zero steps for 0.2 s (docs/PROTOCOL.md 4c).
struct DriveArgs {
  int robot = 0;
  double v_mps = 0.0;
  double w_radps = 0.0;
  double duration_s = 2.0;
  double rate_hz = 30.0;
  std::string group = "drive";
};
int send_drive(const Options& o, const DriveArgs& args);

/// engaged = false: the resume.
int send_estop(const Options& o, bool engaged);

/// Prints every robot's pose, mode and staleness twice a second, until stopped or `duration_s`.
int watch(const Options& o, std::optional<double> duration_s);
/// Waits until `robot` reports `mode` (kExitOk) or the timeout (kExitFailed).
int wait_for(const Options& o, int robot, const std::string& mode);

/// "x,y" texts as waypoints; the error names the first that is not two finite numbers.
jetswarm::Result<std::vector<bus::Waypoint>> parse_waypoints(const std::vector<std::string>& points);
/// "key=value" texts as parameters; the error names the first that is not key=finite number.
jetswarm::Result<std::vector<bus::Param>> parse_params(const std::vector<std::string>& pairs);

}  // namespace jetswarm::swarmctl
