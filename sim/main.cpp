// swarm-sim: runs jetswarm's control code on simulated robots.
#include <sys/wait.h>
#include <unistd.h>
#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "jetswarm/command_line.hpp"
#include "jetswarm/config.hpp"
#include "jetswarm/log.hpp"
#include "jetswarm/mcap/reader.hpp"
#include "jetswarm/sim/bus_report.hpp"
#include "jetswarm/sim/report.hpp"
#include "jetswarm/sim/world.hpp"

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

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "swarm-sim: runs jetswarm's own control code on simulated robots and writes a report.\n"
      "Example: swarm-sim run scenarios/paper_d_swarm_obstacle.toml --out out/d"};
  app.require_subcommand(1);
  std::string log_level = "info";
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error or off");

  auto* run = app.add_subcommand("run", "simulate a scenario and write DIR/trajectories.csv, metrics.json, *.png");
  std::string scenario_path;
  std::string out_dir;
  bool no_plots = false;
  std::optional<std::uint64_t> seed;
  std::optional<double> duration;
  run->add_option("scenario", scenario_path, "scenario file (TOML, see docs/SCENARIOS.md)")->required();
  run->add_option("--out", out_dir, "report directory (created if missing)")->required();
  run->add_flag("--no-plots", no_plots, "write only the CSV and JSON files");
  run->add_option("--seed", seed, "override the scenario's random seed");
  run->add_option("--duration", duration, "override the scenario's duration_s")->check(CLI::PositiveNumber);

  auto* check = app.add_subcommand("check", "load and validate scenario files, print what they contain");
  std::vector<std::string> check_paths;
  check->add_option("scenarios", check_paths, "scenario files")->required();
  bool check_leader = false;
  check->add_flag("--leader", check_leader, "print only the (first group's) leader id of the scenario");

  auto* world = app.add_subcommand(
      "world", "be the floor and the camera for real swarm-fw processes (sim board) through a running swarm-broker");
  std::string world_scenario;
  jetswarm::sim::WorldOptions world_opt;
  world->add_option("scenario", world_scenario, "scenario file: robots, start poses, camera, obstacles")->required();
  world->add_option("--frontend", world_opt.frontend, "the broker's frontend (we publish poses there)");
  world->add_option("--backend", world_opt.backend, "the broker's backend (we read wheels/<id>/ there)");
  world->add_option("--duration", world_opt.duration_s, "stop after this many seconds (default: until Ctrl-C)");
  world->add_flag("--render", world_opt.render,
                  "draw each camera frame and detect the robots with the real vision pipeline (swarm-vision's)");
  std::optional<double> world_drop;
  std::optional<double> world_jitter;
  std::optional<double> world_latency;
  world->add_option("--latency", world_latency, "override the camera's latency_s")->check(CLI::NonNegativeNumber);
  world->add_option("--drop", world_drop, "override the camera's drop_probability (0..1)")
      ->check(CLI::Range(0.0, 0.99));
  world->add_option("--jitter", world_jitter, "override the camera's jitter_s (extra delay, uniform 0..S)")
      ->check(CLI::NonNegativeNumber);
  world->add_option("--robot-configs", world_opt.robot_configs_dir,
                    "write a swarm-fw config per robot (sim board, these endpoints) into this folder first");

  auto* report = app.add_subcommand(
      "report", "the report (CSV, metrics, plots) of a recording of the bus (swarm-record's MCAP file)");
  std::string recording;
  std::string report_scenario;
  std::string report_out;
  bool report_no_plots = false;
  report->add_option("recording", recording, "MCAP file written by swarm-record")->required();
  report
      ->add_option("--scenario", report_scenario,
                   "the scenario the robots ran (robots, formation, obstacles, goal) for the metrics")
      ->required();
  report->add_option("--out", report_out, "report directory (created if missing)")->required();
  report->add_flag("--no-plots", report_no_plots, "write only the CSV and JSON files");

  if (const auto done = jetswarm::parse_command_line(app, argc, argv)) return *done;
  if (!jetswarm::setup_logging("swarm-sim", log_level)) {
    std::fprintf(stderr, "swarm-sim: unknown --log-level '%s'\n", log_level.c_str());
    return jetswarm::kExitBadInput;
  }

  if (*check) {
    int bad = 0;
    for (const auto& p : check_paths) {
      try {
        const auto sc = jetswarm::sim::load_scenario(p);
        if (check_leader) {
          std::printf("%d\n", sc.groups.at(0).leader_id);
          continue;
        }
        std::printf("%s: ok: '%s', %zu robots, %zu groups, %zu obstacles, %zu events, formation %s, safety filter %s\n",
                    p.c_str(), sc.name.c_str(), sc.robots.size(), sc.groups.size(), sc.obstacles.size(),
                    sc.events.size(), sc.groups[0].formation ? sc.groups[0].formation_name.c_str() : "none",
                    sc.robot.safety.enabled ? "on" : "off");
      } catch (const jetswarm::ConfigError& e) {
        std::fprintf(stderr, "swarm-sim: %s\n", e.what());
        bad = jetswarm::kExitBadInput;
      }
    }
    return bad;
  }

  if (*report) {
    jetswarm::sim::Scenario rsc;
    try {
      rsc = jetswarm::sim::load_scenario(report_scenario);
    } catch (const jetswarm::ConfigError& e) {
      std::fprintf(stderr, "swarm-sim: %s\n", e.what());
      return jetswarm::kExitBadInput;
    }
    auto reader = jetswarm::mcap::Reader::open(recording);
    if (!reader) {
      std::fprintf(stderr, "swarm-sim: %s\n", reader.error().c_str());
      return jetswarm::kExitFailed;
    }
    std::vector<jetswarm::sim::BusRecord> records;
    while (auto m = reader.value().next())
      records.push_back({std::string(m->topic), m->log_time_ns, {m->payload.begin(), m->payload.end()}});
    if (!reader.value().problem().empty()) spdlog::warn("{}: {}", recording, reader.value().problem());
    jetswarm::sim::Result r;
    r.samples = jetswarm::sim::samples_from_bus(rsc, records);
    if (r.samples.empty()) {
      std::fprintf(stderr, "swarm-sim: %s has no poses (sim/truth or poses topic)\n", recording.c_str());
      return jetswarm::kExitFailed;
    }
    r.metrics = jetswarm::sim::compute_metrics(rsc, r.samples);
    spdlog::info("{}: {} messages, {} pose frames, {:.1f} s", recording, records.size(), r.samples.size(),
                 r.metrics.simulated_s);
    const std::string err = jetswarm::sim::write_report(report_out, rsc, r);
    if (!err.empty()) {
      std::fprintf(stderr, "swarm-sim: %s\n", err.c_str());
      return jetswarm::kExitFailed;
    }
    if (!report_no_plots && run_plotter(report_out) != 0) spdlog::warn("plotting failed; CSV and JSON are complete");
    std::fputs(jetswarm::sim::metrics_json(rsc, r.metrics).c_str(), stdout);
    std::printf("report: %s\n", std::filesystem::absolute(report_out).c_str());
    return jetswarm::kExitOk;
  }

  if (*world) {
    try {
      jetswarm::sim::Scenario wsc = jetswarm::sim::load_scenario(world_scenario);
      if (world_drop) wsc.camera.drop_probability = *world_drop;
      if (world_jitter) wsc.camera.jitter_s = *world_jitter;
      if (world_latency) wsc.camera.latency_s = *world_latency;
      return jetswarm::sim::run_world(wsc, world_opt);
    } catch (const jetswarm::ConfigError& e) {
      std::fprintf(stderr, "swarm-sim: %s\n", e.what());
      return jetswarm::kExitBadInput;
    }
  }

  jetswarm::sim::Scenario sc;
  try {
    sc = jetswarm::sim::load_scenario(scenario_path);
  } catch (const jetswarm::ConfigError& e) {
    std::fprintf(stderr, "swarm-sim: %s\n", e.what());
    return jetswarm::kExitBadInput;
  }
  if (seed) sc.seed = *seed;
  if (duration) sc.duration_s = *duration;

  spdlog::info("running '{}': {} robots, {:.0f} s simulated", sc.name, sc.robots.size(), sc.duration_s);
  const auto wall0 = std::chrono::steady_clock::now();
  auto last_report = wall0;
  jetswarm::sim::RunOptions options;
  options.progress = [&](double t_s) {
    const auto now = std::chrono::steady_clock::now();
    if (now - last_report > std::chrono::seconds(2)) {
      spdlog::info("simulated {:.0f} / {:.0f} s", t_s, sc.duration_s);
      last_report = now;
    }
    return true;
  };
  jetswarm::sim::Simulator sim(sc);
  const auto result = sim.run(options);
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  const auto& m = result.metrics;
  spdlog::info("done: {:.1f} s simulated in {:.2f} s wall ({:.0f}x real time)", m.simulated_s, wall_s,
               m.simulated_s / std::max(wall_s, 1e-9));

  const std::string err = jetswarm::sim::write_report(out_dir, sc, result);
  if (!err.empty()) {
    std::fprintf(stderr, "swarm-sim: %s\n", err.c_str());
    return jetswarm::kExitFailed;
  }
  if (!no_plots && run_plotter(out_dir) != 0) spdlog::warn("plotting failed; CSV and JSON are complete");
  std::fputs(jetswarm::sim::metrics_json(sc, m).c_str(), stdout);
  std::printf("report: %s\n", std::filesystem::absolute(out_dir).c_str());
  return jetswarm::kExitOk;
}
