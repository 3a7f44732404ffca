// A robot's config file (firmware/app/robot.example.toml, docs/CONFIG.md): what `swarm-fw run` reads.
// [robot], [bus] and [board] are read here; every key of [control], [leader] and [safety] is a row of
// jetswarm::model's table (shared/model/control_config.hpp), which the writer (`swarm-sim world`
// writes its robots' files with it) and docs/CONFIG.md read too.
#pragma once

#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/fw/robot_app.hpp"
#include "jetswarm/fw/robot_config.hpp"

namespace jetswarm::fw {

/// Everything `swarm-fw run` reads from the robot's config file.
struct RunConfig {
  RobotAppConfig app;
  BoardConfig board;
  std::string frontend = std::string(bus::kDefaultFrontend);  // the broker's XSUB (we publish there)
  std::string backend = std::string(bus::kDefaultBackend);    // the broker's XPUB (we subscribe there)
  std::string wheels_endpoint;  // sim board: where wheels/<id>/ go (default: the frontend)
  std::optional<bus::CurveClientKeys> curve;
  std::string calibration_path;  // [robot] calibration: the wheel calibration file (swarm-fw calibrate)
};

/// Reads a robot config. Throws ConfigError naming file, line and key.
RunConfig load_run_config(const std::string& path);
/// The same from text (`source_name` stands in for the file name in errors).
RunConfig parse_run_config(std::string_view text, const std::string& source_name);

/// A robot config file that parse_run_config reads back into the same values: [robot] id and clock,
/// [bus] endpoints, [board] type and bus, and every key of the table. CURVE keys and wheel
/// calibrations are not written (they are files of their own). `comment` heads the file.
std::string write_run_config_toml(const RunConfig& config, std::string_view comment);

}  // namespace jetswarm::fw
