#include "jetswarm/fw/cli.hpp"

#include <cmath>
#include <cstdlib>

#include "jetswarm/command_line.hpp"
#include "jetswarm/fw/bench.hpp"
#include "jetswarm/version.hpp"

namespace jetswarm::fw {

std::string version_string() {
#if defined(__aarch64__)
  const char* arch = "aarch64";
#elif defined(__x86_64__)
  const char* arch = "x86_64";
#elif defined(__arm__)
  const char* arch = "arm";
#elif defined(__riscv)
  const char* arch = "riscv";
#else
  const char* arch = "unknown architecture";
#endif
#if defined(__clang__)
  const std::string compiler = "clang " __clang_version__;
#elif defined(__GNUC__)
  const std::string compiler = "g++ " __VERSION__;
#else
  const std::string compiler = "unknown compiler";
#endif
  return std::string("swarm-fw ") + kVersion + " (" + arch + ", " + compiler + ")";
}

CLI::Validator finite_number() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        char* end = nullptr;
        const double v = std::strtod(text.c_str(), &end);
        if (end == text.c_str()) return {};  // not a number at all: CLI11's conversion says so
        if (!std::isfinite(v)) return "must be a finite number, got " + text;
        return {};
      },
      "");
}

void add_global_options(CLI::App& app, CliContext& ctx) {
  app.require_subcommand(1);
  app.fallthrough();  // inherited by subcommands: `swarm-fw motor stop --dry-run` works too
  app.footer(
      "Global options (--config, --board, --bus, --address, --dry-run, --i2c-trace) go before or after the "
      "subcommand; swarm-fw --help lists them. Bench test walk-through: docs/HARDWARE.md.");
  app.set_version_flag("--version", version_string(), "print the version and the target architecture");
  auto& g = ctx.global;
  // No parse-time checks on --config and --board: `motor stop` must run whatever they say (it stops without
  // a config and then reports the problem); the commands check them when they load the config.
  app.add_option("-c,--config", g.config_path, "robot config (TOML; its [board] table), e.g. /etc/jetswarm/robot.toml");
  app.add_option("--board", g.board, "override [board].type: adafruit, waveshare, waveshare-hat or sim");
  app.add_option("--bus", g.bus, "override [board].bus: the N of /dev/i2c-N (Jetson Nano: 1, Orin Nano: 7)");
  app.add_option("--address", g.address, "override [board].address, e.g. 0x60");
  app.add_flag("--i2c-trace", g.i2c_trace, "print every I2C transfer: W <bus> 0x<addr> 0x<reg> 0x<value>");
  app.add_flag("--dry-run", g.dry_run,
               "use an emulated board in this process instead of /dev/i2c-N (with --i2c-trace: "
               "see what would be written)");
  app.add_option("--log-level", g.log_level, "trace, debug, info, warn, error or off");
}

void add_i2c_command(CLI::App& app, CliContext& ctx) {
  auto* i2c = app.add_subcommand("i2c", "I2C bus tools");
  i2c->require_subcommand(1);
  auto* scan = i2c->add_subcommand("scan", "list the addresses that answer on a bus (like i2cdetect -r)");
  auto bus = std::make_shared<std::optional<int>>();
  scan->add_option("--bus", *bus, "bus to scan (default: the board's bus)");
  scan->callback([&ctx, bus] { ctx.action = [&ctx, bus] { return i2c_scan(ctx.global, *bus); }; });
}

void add_motor_command(CLI::App& app, CliContext& ctx) {
  auto* motor = app.add_subcommand("motor", "drive the wheels for a bench test; motors stop at the end and on Ctrl-C");
  motor->require_subcommand(1);

  auto set_args = std::make_shared<MotorSetArgs>();
  auto* set =
      motor->add_subcommand("set", "run both wheels at fixed duties (or m/s with --mps) for a while, then stop");
  set->add_option("-l,--left", set_args->left, "left wheel: duty -1..1 (positive: forward), or m/s with --mps")
      ->required()
      ->check(finite_number());
  set->add_option("-r,--right", set_args->right, "right wheel: duty -1..1, or m/s with --mps")
      ->required()
      ->check(finite_number());
  set->add_option("-d,--duration", set_args->duration_s, "seconds to run before stopping")
      ->capture_default_str()
      ->check(finite_number());
  set->add_flag("--mps", set_args->mps, "--left/--right are wheel speeds in m/s, through the config's calibration");
  set->callback([&ctx, set_args] { ctx.action = [&ctx, set_args] { return motor_set(ctx.global, *set_args); }; });

  auto* stop = motor->add_subcommand("stop", "turn every motor output off (what systemd runs after swarm-fw exits)");
  stop->callback([&ctx] { ctx.action = [&ctx] { return motor_stop(ctx.global); }; });

  auto sweep_args = std::make_shared<SweepArgs>();
  auto* sweep = motor->add_subcommand("sweep",
                                      "ramp each wheel forward and back, printing each step (check "
                                      "direction and dead band; lift the robot first)");
  sweep->add_option("--wheel", sweep_args->wheel, "left, right or both")->capture_default_str();
  sweep->add_option("--max", sweep_args->max_duty, "largest duty of the ramp")
      ->capture_default_str()
      ->check(finite_number());
  sweep->add_option("--steps", sweep_args->steps, "steps from 0 to --max")->capture_default_str();
  sweep->add_option("--step-duration", sweep_args->step_s, "seconds per step")
      ->capture_default_str()
      ->check(finite_number());
  sweep->callback(
      [&ctx, sweep_args] { ctx.action = [&ctx, sweep_args] { return motor_sweep(ctx.global, *sweep_args); }; });
}

void add_battery_command(CLI::App& app, CliContext& ctx) {
  auto* bat = app.add_subcommand("battery", "battery voltage and current (waveshare board only: its INA219 at 0x41)");
  bat->callback([&ctx] { ctx.action = [&ctx] { return battery(ctx.global); }; });
}

int run_action(CliContext& ctx) { return run_command("swarm-fw", ctx.global.log_level, ctx.action); }

}  // namespace jetswarm::fw
