#include "jetswarm/swarmctl/command_line.hpp"

#include "jetswarm/bus/messages.hpp"
#include "jetswarm/checks/cli.hpp"
#include "jetswarm/command_line.hpp"
#include "jetswarm/model/formation_command.hpp"

namespace jetswarm::swarmctl {

const char* const kDescription =
    R"(swarmctl: the operator's commands to the swarm, through swarm-broker. Each command is repeated until
every robot's state confirms it (or --timeout), and swarmctl says which robots did not.
Groups: a group is a named set of robots with its own formation and goal (several share the floor). A
formation command defines a group: its leader and followers (or a preset's --members) become its members
and leave any other group. goal, path and params with --group NAME go to that group's robots only; a robot
in no group stays idle. Without --group every command is for the default group (""), as before groups.
Examples:
  swarmctl formation triangle --leader 1 --spacing 0.3
  swarmctl goal 5.8 8.0 --speed 0.12
  swarmctl formation wedge --group red --leader 4 --members 5,6
  swarmctl goal 2.0 1.0 --group red
  swarmctl resume            (robots start e-stopped)
  swarmctl drive 3 0.1 0.5 --duration 2   (robot 3 under a user's velocity steps: v m/s, w rad/s)
  swarmctl estop
  swarmctl watch)";

namespace {

// The modes a robot's state can show, by the names its state carries (bus::to_string: the schema's enum).
std::vector<std::string> mode_names() {
  std::vector<std::string> out;
  for (int m = 0; m <= static_cast<int>(bus::kLastMode); ++m)
    out.emplace_back(bus::to_string(static_cast<bus::Mode>(m)));
  return out;
}

// Makes `sub` the command to run when it is given.
void runs(CLI::App* sub, Invocation& inv, std::function<int()> command) {
  sub->callback([&inv, command = std::move(command)] { inv.command = command; });
}

}  // namespace

void define_command_line(CLI::App& app, Invocation& inv) {
  app.require_subcommand(1);
  Options& o = inv.options;
  app.add_option("--frontend", o.frontend,
                 "the broker's frontend (commands are published there); several brokers: a comma-separated list")
      ->check(checks::endpoints());
  app.add_option("--backend", o.backend,
                 "the broker's backend (robot states are read there); several brokers: a comma-separated list")
      ->check(checks::endpoints());
  app.add_option("--robots", o.robots, "robot ids that must confirm (default: every robot heard within 1 s)")
      ->delimiter(',');
  app.add_option("--timeout", o.timeout_s, "seconds to wait for confirmation")
      ->check(checks::finite_in(0.0, 3600.0, true));
  app.add_option("--log-level", inv.log_level, "trace, debug, info, warn, error or off");
  app.add_option("--offset-d", o.limits.offset_d_m, "the robots' offset point d, m (checks a preset formation)")
      ->check(checks::finite_in(0.0, 1.0, true));

  auto* formation = app.add_subcommand("formation", "set the formation: a preset, or the one of a scenario file");
  FormationArgs& f = inv.formation;
  const std::vector<std::string> presets(model::preset_names().begin(), model::preset_names().end());
  std::string presets_text;
  for (const auto& p : presets) presets_text += (presets_text.empty() ? "" : ", ") + p;
  formation->add_option("preset", f.preset, "a preset: " + presets_text)->check(checks::one_of("preset", presets));
  formation->add_option("--leader", f.leader_id, "the leader's robot id");
  formation->add_option("--spacing", f.spacing_m, "metres between neighbours")
      ->check(checks::finite_in(0.0, 1e9, true));
  formation->add_option("--scenario", f.scenario,
                        "take leader and followers from this scenario file (every group of it, each by its name)");
  formation->add_option("--group", f.group, "the group this formation defines (default: the default group)");
  formation
      ->add_option("--members", f.members,
                   "a preset's robots besides the leader, in order (a named group needs them; the default "
                   "group without them: every robot heard)")
      ->delimiter(',');
  formation
      ->add_option("--assign", f.assign,
                   "order: the k-th member takes the preset's k-th slot; nearest: each takes a slot near where it "
                   "stands now (from the next camera frame; the least total travel, so paths do not cross)")
      ->check(CLI::IsMember({"order", "nearest"}))
      ->capture_default_str();
  runs(formation, inv, [&inv] { return send_formation(inv.options, inv.formation); });

  auto* goal = app.add_subcommand("goal", "send the leader to a goal (x y in metres, floor frame)");
  GoalArgs& g = inv.goal;
  goal->add_option("xy", g.xy_m, "x y")->expected(2)->check(checks::finite_in(-1e9, 1e9));
  goal->add_option("--speed", g.speed_mps, "nominal speed, m/s")->check(checks::finite_in(0.0, 1e9, true));
  goal->add_option("--scenario", g.scenario, "take the goal and speed of every group from this scenario file");
  goal->add_option("--group", g.group, "the group whose leader goes (default: the default group)");
  runs(goal, inv, [&inv] { return send_goal(inv.options, inv.goal); });

  auto* path = app.add_subcommand("path", "send the leader along waypoints: x1,y1 x2,y2 ...");
  path->add_option("points", inv.path_points, "waypoints as x,y")->required();
  path->add_option("--speed", inv.path_speed_mps, "speed along the path, m/s")
      ->check(checks::finite_in(0.0, 1e9, true));
  path->add_option("--group", inv.path_group, "the group whose leader goes (default: the default group)");
  runs(path, inv, [&inv] { return send_path(inv.options, inv.path_points, inv.path_speed_mps, inv.path_group); });

  auto* params = app.add_subcommand("params", "set control parameters: key=value ... (e.g. k_l_per_s=1.5)");
  params->add_option("pairs", inv.param_pairs, "key=value pairs")->required();
  params->add_option("--group", inv.params_group, "the group whose robots take them (default: the default group)");
  runs(params, inv, [&inv] { return send_params(inv.options, inv.param_pairs, inv.params_group); });

  runs(app.add_subcommand("estop", "stop every robot now (latched until resume)"), inv,
       [&inv] { return send_estop(inv.options, true); });
  runs(app.add_subcommand("resume", "release the e-stop"), inv, [&inv] { return send_estop(inv.options, false); });

  auto* drive = app.add_subcommand(
      "drive",
      "drive one robot by velocity steps (v m/s, w rad/s) through its safety filter: a test of the external task");
  DriveArgs& d = inv.drive;
  drive->add_option("robot", d.robot, "robot id")->required()->check(CLI::Range(0, 65535));
  drive->add_option("v", d.v_mps, "linear velocity, m/s")
      ->required()
      ->check(checks::finite_in(-bus::kMaxSpeed_mps, bus::kMaxSpeed_mps));
  drive->add_option("w", d.w_radps, "angular velocity, rad/s (CCW)")
      ->required()
      ->check(checks::finite_in(-bus::kMaxTurnRate_radps, bus::kMaxTurnRate_radps));
  drive->add_option("--duration", d.duration_s, "seconds to drive, then zero steps")
      ->check(checks::finite_in(0.0, 60.0));
  drive->add_option("--rate", d.rate_hz, "steps a second")->check(checks::finite_in(1.0, 200.0));
  drive->add_option("--group", d.group, "the group the robot joins for it (default: drive)");
  runs(drive, inv, [&inv] { return send_drive(inv.options, inv.drive); });

  auto* watch_cmd = app.add_subcommand("watch", "print every robot's pose, mode and staleness live");
  watch_cmd->add_option("--duration", inv.watch_duration_s, "stop after this many seconds")
      ->check(checks::finite_in(0.0, 1e9, true));
  runs(watch_cmd, inv, [&inv] { return watch(inv.options, inv.watch_duration_s); });

  auto* wait = app.add_subcommand("wait", "wait until a robot reports a mode (e.g. goal_reached)");
  wait->add_option("--robot", inv.wait_robot, "robot id");
  wait->add_option("--mode", inv.wait_mode, "the mode to wait for (a robot state's mode: idle, goal_reached, ...)")
      ->check(checks::one_of("mode", mode_names()));
  runs(wait, inv, [&inv] { return wait_for(inv.options, inv.wait_robot, inv.wait_mode); });
}

int run(const Invocation& inv) { return run_command("swarmctl", inv.log_level, inv.command); }

}  // namespace jetswarm::swarmctl
