#include "jetswarm/sim/cli.hpp"
#include "jetswarm/sim/lockstep_server.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <vector>

#include "jetswarm/command_line.hpp"
#include "jetswarm/config.hpp"
#include "jetswarm/exit_code.hpp"
#include "jetswarm/log.hpp"
#include "jetswarm/mcap/reader.hpp"
#include "jetswarm/sim/bus_report.hpp"
#include "jetswarm/sim/foxglove_mcap.hpp"
#include "jetswarm/sim/report.hpp"
#include "jetswarm/sim/simulator.hpp"
#include "jetswarm/sim/world.hpp"

namespace jetswarm::sim {
namespace {

// Runs the plotting script with Debian's Python (matplotlib); returns its exit status.
int run_plotter(const std::string& dir) {
  const char* env = std::getenv("JETSWARM_PLOT_SCRIPT");
  const std::string script = env != nullptr ? env : JETSWARM_PLOT_SCRIPT;
  const std::string python = "/usr/bin/python3";
  if (!std::filesystem::exists(script) || !std::filesystem::exists(python)) {
    spdlog::warn("plots skipped: {} or {} not found", script, python);
    return -1;
  }
  const pid_t pid = fork();
  if (pid == 0) {
    execl(python.c_str(), python.c_str(), script.c_str(), dir.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  int status = 0;
  if (pid < 0 || waitpid(pid, &status, 0) < 0) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// Writes the CSV and JSON files and (unless no_plots) the plots into out_dir; prints the metrics and
// where the report is.
int finish_report(const std::string& out_dir, const Scenario& scenario, const Result& result, bool no_plots,
                  double csv_rate_hz) {
  const std::string err = write_report(out_dir, scenario, result, csv_rate_hz);
  if (!err.empty()) {
    std::fprintf(stderr, "swarm-sim: %s\n", err.c_str());
    return kExitFailed;
  }
  if (!no_plots && run_plotter(out_dir) != 0) spdlog::warn("plotting failed; CSV and JSON are complete");
  std::fputs(metrics_json(scenario, result.metrics).c_str(), stdout);
  std::printf("report: %s\n", std::filesystem::absolute(out_dir).c_str());
  return kExitOk;
}

struct RunArgs {
  std::string scenario_path;
  std::string out_dir;
  bool no_plots = false;
  double csv_rate_hz = kDefaultCsvRateHz;
  std::optional<std::uint64_t> seed;
  std::optional<double> duration_s;
  std::string mcap;  // "": none
};

int run_scenario(const RunArgs& args) {
  Scenario sc = load_scenario(args.scenario_path);
  if (args.seed) sc.seed = *args.seed;
  if (args.duration_s) sc.duration_s = *args.duration_s;

  spdlog::info("running '{}': {} robots, {:.0f} s simulated", sc.name, sc.robots.size(), sc.duration_s);
  const auto wall0 = std::chrono::steady_clock::now();
  auto last_report = wall0;
  RunOptions options;
  options.progress = [&](double t_s) {
    const auto now = std::chrono::steady_clock::now();
    if (now - last_report > std::chrono::seconds(2)) {
      spdlog::info("simulated {:.0f} / {:.0f} s", t_s, sc.duration_s);
      last_report = now;
    }
    return true;
  };
  Simulator sim(sc);
  const auto start_ns = static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count());
  const auto result = sim.run(options);
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  const auto& m = result.metrics;
  spdlog::info("done: {:.1f} s simulated in {:.2f} s wall ({:.0f}x real time)", m.simulated_s, wall_s,
               m.simulated_s / std::max(wall_s, 1e-9));
  if (!args.mcap.empty()) {
    const auto written = write_foxglove_mcap(args.mcap, sc, result, start_ns);
    if (!written) {
      std::fprintf(stderr, "swarm-sim: --mcap: %s\n", written.error().message.c_str());
      return kExitFailed;
    }
    spdlog::info("{}: {} messages on the Foxglove channels (docs/FOXGLOVE.md)", args.mcap, written.value());
  }
  return finish_report(args.out_dir, sc, result, args.no_plots, args.csv_rate_hz);
}

struct CheckArgs {
  std::vector<std::string> paths;
  bool leader_only = false;
  bool leaders = false;
};

int check_scenarios(const CheckArgs& args) {
  int bad = kExitOk;
  for (const auto& p : args.paths) {
    try {
      const auto sc = load_scenario(p);
      if (args.leader_only) {
        std::printf("%d\n", sc.groups.at(0).leader_id);
        continue;
      }
      if (args.leaders) {
        for (const auto& g : sc.groups) std::printf("%d\n", g.leader_id);
        continue;
      }
      std::printf("%s: ok: '%s', %zu robots, %zu groups, %zu obstacles, %zu events, formation %s, safety filter %s\n",
                  p.c_str(), sc.name.c_str(), sc.robots.size(), sc.groups.size(), sc.obstacles.size(), sc.events.size(),
                  sc.groups[0].formation ? sc.groups[0].formation_name.c_str() : "none",
                  sc.control.robot.safety.enabled ? "on" : "off");
    } catch (const ConfigError& e) {
      std::fprintf(stderr, "swarm-sim: %s\n", e.what());
      bad = kExitBadInput;
    }
  }
  return bad;
}

struct WorldArgs {
  std::string scenario_path;
  WorldOptions options;
  CameraOverrides camera;
};

struct ReportArgs {
  std::string recording;
  std::string scenario_path;
  std::string out_dir;
  bool no_plots = false;
  double csv_rate_hz = kDefaultCsvRateHz;
};

int report_recording(const ReportArgs& args) {
  const Scenario sc = load_scenario(args.scenario_path);
  auto reader = mcap::Reader::open(args.recording);
  if (!reader) {
    std::fprintf(stderr, "swarm-sim: %s\n", reader.error().message.c_str());
    return kExitFailed;
  }
  std::vector<BusRecord> records;
  while (auto m = reader.value().next())
    records.push_back({std::string(m->topic), m->log_time_ns, {m->payload.begin(), m->payload.end()}});
  if (!reader.value().problem().empty()) spdlog::warn("{}: {}", args.recording, reader.value().problem());
  Result r;
  r.samples = samples_from_bus(sc, records);
  if (r.samples.empty()) {
    std::fprintf(stderr, "swarm-sim: %s has no poses (sim/truth or poses topic)\n", args.recording.c_str());
    return kExitFailed;
  }
  r.metrics = compute_metrics(sc, r.samples);
  // The figures are scored per the scenario's groups; the robots' own states say which they were in.
  for (const auto& m : group_mismatches(sc, groups_from_bus(records)))
    spdlog::warn("{}: {}: per-group figures assume the scenario's groups", args.recording, m);
  spdlog::info("{}: {} messages, {} pose frames, {:.1f} s", args.recording, records.size(), r.samples.size(),
               r.metrics.simulated_s);
  return finish_report(args.out_dir, sc, r, args.no_plots, args.csv_rate_hz);
}

void add_csv_rate_option(CLI::App& command, double& rate_hz) {
  command
      .add_option("--csv-rate", rate_hz,
                  "rows a second in trajectories.csv (default 10; 0: one per control step; the metrics use every step)")
      ->check(finite_in(0.0, 1000.0));
}

}  // namespace

void apply_camera_overrides(Scenario& scenario, const CameraOverrides& overrides) {
  if (overrides.drop_probability) scenario.camera.drop_probability = *overrides.drop_probability;
  if (overrides.jitter_s) scenario.camera.jitter_s = *overrides.jitter_s;
  if (overrides.latency_s) scenario.camera.latency_s = *overrides.latency_s;
}

void add_global_options(CLI::App& app, CliContext& ctx) {
  app.require_subcommand(1);
  app.add_option("--log-level", ctx.log_level, "trace, debug, info, warn, error or off");
}

void add_run_command(CLI::App& app, CliContext& ctx) {
  auto* run = app.add_subcommand("run", "simulate a scenario and write DIR/trajectories.csv, metrics.json, *.png");
  auto args = std::make_shared<RunArgs>();
  run->add_option("scenario", args->scenario_path, "scenario file (TOML, see docs/SCENARIOS.md)")->required();
  run->add_option("--out", args->out_dir, "report directory (created if missing)")->required();
  run->add_flag("--no-plots", args->no_plots, "write only the CSV and JSON files");
  add_csv_rate_option(*run, args->csv_rate_hz);
  run->add_option("--seed", args->seed, "override the scenario's random seed");
  run->add_option("--duration", args->duration_s, "override the scenario's duration_s")
      ->check(CLI::PositiveNumber & finite_in(0.0, 1e7));
  run->add_option("--mcap", args->mcap,
                  "also write the run as an MCAP file of Foxglove channels (scene, /tf, plots: docs/FOXGLOVE.md)");
  run->callback([&ctx, args] { ctx.action = [args] { return run_scenario(*args); }; });
}

void add_check_command(CLI::App& app, CliContext& ctx) {
  auto* check = app.add_subcommand("check", "load and validate scenario files, print what they contain");
  auto args = std::make_shared<CheckArgs>();
  check->add_option("scenarios", args->paths, "scenario files")->required();
  check->add_flag("--leader", args->leader_only, "print only the (first group's) leader id of the scenario");
  check->add_flag("--leaders", args->leaders, "print only every group's leader id, one a line, in [[groups]] order");
  check->callback([&ctx, args] { ctx.action = [args] { return check_scenarios(*args); }; });
}

void add_world_command(CLI::App& app, CliContext& ctx) {
  auto* world = app.add_subcommand(
      "world", "be the floor and the camera for real swarm-fw processes (sim board) through a running swarm-broker");
  auto args = std::make_shared<WorldArgs>();
  auto& o = args->options;
  world->add_option("scenario", args->scenario_path, "scenario file: robots, start poses, camera, obstacles")
      ->required();
  world->add_option("--frontend", o.frontend,
                    "the broker's frontend (we publish poses there); several brokers: a comma-separated list");
  world->add_option("--backend", o.backend,
                    "the broker's backend (we read wheels/<id>/ there); several brokers: a comma-separated list");
  world->add_option("--wheels-bind", o.wheels_bind,
                    "take the sim boards' wheels/<id>/ on a socket bound here (e.g. 'tcp://127.0.0.1:*'), written "
                    "into --robot-configs: a direct link, off the broker, as a real robot's motors are");
  world->add_option("--duration", o.duration_s, "stop after this many seconds (default: until Ctrl-C)");
  world->add_flag("--render", o.render,
                  "draw each camera frame and detect the robots with the real vision pipeline (swarm-vision's)");
  world->add_option("--frames-bind", o.frames_bind,
                    "--render: publish each camera's frames on a PUB socket bound here (tcp://127.0.0.1:* or "
                    "ipc:///tmp/NAME; prints 'frames EP') for one swarm-vision per camera (--source zmq:EP#ID), "
                    "instead of detecting in this process");
  world->add_option("--camera-configs", o.camera_configs_dir,
                    "with --frames-bind: write each camera's swarm-vision config (camera_ID.toml and its calibration "
                    "files) into this folder first");
  auto& cam = args->camera;
  world->add_option("--latency", cam.latency_s, "override the camera's latency_s")->check(CLI::NonNegativeNumber);
  world->add_option("--drop", cam.drop_probability, "override the camera's drop_probability (0..1)")
      ->check(CLI::Range(0.0, 0.99));
  world->add_option("--jitter", cam.jitter_s, "override the camera's jitter_s (extra delay, uniform 0..S)")
      ->check(CLI::NonNegativeNumber);
  world->add_option("--robot-configs", o.robot_configs_dir,
                    "write a swarm-fw config per robot (sim board, these endpoints) into this folder first");
  world->callback([&ctx, args] {
    ctx.action = [args] {
      Scenario sc = load_scenario(args->scenario_path);
      apply_camera_overrides(sc, args->camera);
      return run_world(sc, args->options);
    };
  });
}

void add_lockstep_command(CLI::App& app, CliContext& ctx) {
  auto* lockstep = app.add_subcommand(
      "lockstep", "serve the simulator to a user's script, stepped by it (Python: jetswarm.simulate; docs/PYTHON.md)");
  struct LockstepArgs {
    std::string scenario_path;
    std::string bind = "tcp://127.0.0.1:*";
    std::optional<std::uint64_t> seed;
    double idle_timeout_s = 600.0;
  };
  auto args = std::make_shared<LockstepArgs>();
  lockstep->add_option("scenario", args->scenario_path, "scenario file: robots, start poses, camera, wheels, obstacles")
      ->required();
  lockstep->add_option("--bind", args->bind, "the REP socket's address (prints 'endpoint EP' once bound)");
  lockstep->add_option("--seed", args->seed, "override the scenario's random seed");
  lockstep->add_option("--idle-timeout", args->idle_timeout_s, "exit (status 1) after this long without a request, s")
      ->check(finite_in(0.1, 1e6));
  lockstep->callback([&ctx, args] {
    ctx.action = [args] {
      Scenario sc = load_scenario(args->scenario_path);
      if (args->seed) sc.seed = *args->seed;
      return serve_lockstep(sc, args->bind, args->idle_timeout_s);
    };
  });
}

void add_report_command(CLI::App& app, CliContext& ctx) {
  auto* report = app.add_subcommand(
      "report", "the report (CSV, metrics, plots) of a recording of the bus (swarm-record's MCAP file)");
  auto args = std::make_shared<ReportArgs>();
  report->add_option("recording", args->recording, "MCAP file written by swarm-record")->required();
  report
      ->add_option("--scenario", args->scenario_path,
                   "the scenario the robots ran (robots, formation, obstacles, goal) for the metrics")
      ->required();
  report->add_option("--out", args->out_dir, "report directory (created if missing)")->required();
  report->add_flag("--no-plots", args->no_plots, "write only the CSV and JSON files");
  add_csv_rate_option(*report, args->csv_rate_hz);
  report->callback([&ctx, args] { ctx.action = [args] { return report_recording(*args); }; });
}

int run_action(CliContext& ctx) {
  if (!setup_logging("swarm-sim", ctx.log_level)) {
    std::fprintf(stderr, "swarm-sim: unknown --log-level '%s'\n", ctx.log_level.c_str());
    return kExitBadInput;
  }
  if (!ctx.action) {
    std::fprintf(stderr, "swarm-sim: no command given (try --help)\n");
    return kExitBadInput;
  }
  try {
    return ctx.action();
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "swarm-sim: %s\n", e.what());
    return kExitBadInput;
  }
}

}  // namespace jetswarm::sim
