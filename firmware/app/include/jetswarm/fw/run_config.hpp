// A robot's config file (firmware/app/robot.example.toml, docs/CONFIG.md): what `swarm-fw run` reads.
// Every number and flag of [control], [leader] and [safety] is one row of one table (number_keys,
// flag_keys) that the loader, the writer (`swarm-sim world` writes its robots' files with it) and the
// key reference (`swarm-fw config-reference`, docs/CONFIG.md) all read: a key is added in one place.
#pragma once

#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/fw/robot_app.hpp"
#include "jetswarm/fw/robot_config.hpp"

namespace jetswarm::fw {

/// The largest pose_timeout_s, leader_timeout_s, max_prediction_s and watchdog_s accepted: a huge
/// value (1e300) would switch a stop off.
constexpr double kMaxStopTimeout_s = 2.0;

/// Everything `swarm-fw run` reads from the robot's config file.
struct RunConfig {
  RobotAppConfig app;
  BoardConfig board;
  std::string frontend = std::string(bus::kDefaultFrontend);  // the broker's XSUB (we publish there)
  std::string backend = std::string(bus::kDefaultBackend);    // the broker's XPUB (we subscribe there)
  std::string wheels_endpoint;  // sim board: where wheels/<id>/ go (default: the frontend)
  std::optional<bus::CurveClientKeys> curve;
  double control_rate_hz = 50.0;
  double watchdog_s = 0.2;       // the wheels stop when the loop has not run for this long
  std::string calibration_path;  // [robot] calibration: the wheel calibration file (swarm-fw calibrate)
};

/// One number of a robot's config: its table and key, unit, bounds, what it is, and the field it sets.
/// The default is the field's value in a default RunConfig (written once, in the struct).
struct NumberKey {
  std::string_view table;  // control, leader or safety
  std::string_view key;
  std::string_view unit;  // "" for a ratio
  double min;             // the lowest value accepted ...
  bool min_open;          // ... itself refused (a key that must be > min)
  double max;             // the highest accepted (infinity: no bound)
  std::string_view doc;
  double& (*field)(RunConfig&);
};
/// One true/false key.
struct FlagKey {
  std::string_view table;
  std::string_view key;
  std::string_view doc;
  bool& (*field)(RunConfig&);
};
std::span<const NumberKey> number_keys();
std::span<const FlagKey> flag_keys();

/// Reads a robot config. Throws ConfigError naming file, line and key.
RunConfig load_run_config(const std::string& path);
/// The same from text (`source_name` stands in for the file name in errors).
RunConfig parse_run_config(std::string_view text, const std::string& source_name);

/// A robot config file that parse_run_config reads back into the same values: [robot] id and clock,
/// [bus] endpoints, [board] type and bus, and every key of the table. CURVE keys and wheel
/// calibrations are not written (they are files of their own). `comment` heads the file.
std::string write_run_config_toml(const RunConfig& config, std::string_view comment);

/// docs/CONFIG.md: every table key with its unit, default and bounds (`swarm-fw config-reference`).
std::string config_reference_markdown();

}  // namespace jetswarm::fw
