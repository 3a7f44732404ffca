// The command lines of swarm-vision and swarm-calibrate: each subcommand is registered by one
// add_*_command function, so each main.cpp is a list of them; run_vision / run_calibrate run the chosen
// command after parsing and return the exit status (jetswarm/exit_code.hpp).
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <functional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "jetswarm/result.hpp"

namespace jetswarm::vision {

// ---- swarm-vision ----

enum class VisionCommand { run, tune, check, cameras };

struct VisionCliContext {
  std::string config_path;
  std::string source;
  std::string frontend;
  std::string log_level = "info";
  std::uint64_t max_frames = 0;
  bool no_pace = false;
  bool loop = false;
  bool show = false;
  std::string poses_out;
  bool recorded_stamps = false;
  /// Set by the chosen subcommand's callback; `run` when none is given.
  VisionCommand command = VisionCommand::run;
};

/// --config, --source, --frontend, --log-level; options given after a subcommand fall through to them.
/// At most one subcommand; none is `run`.
void add_vision_options(CLI::App& app, VisionCliContext& context);
/// `run` and its options, which are also the app's own (run is the default).
void add_run_command(CLI::App& app, VisionCliContext& context);
void add_tune_command(CLI::App& app, VisionCliContext& context);
void add_check_command(CLI::App& app, VisionCliContext& context);
void add_cameras_command(CLI::App& app, VisionCliContext& context);

/// Runs the chosen command. No --config (but for `cameras`), a bad --log-level, or a bad config,
/// calibration or floor file is a message on stderr and kExitBadInput.
int run_vision(const VisionCliContext& context);

// ---- swarm-calibrate ----

struct IntrinsicsArgs {
  std::string board = "9x6";
  double square_m = 0.0;
  std::string out;
  std::vector<std::string> images;
  int camera = -1;
  int views = 20;
};

struct FloorArgs {
  std::string calibration;
  std::string points;
  std::string aruco;
  std::string image;
  int camera = -1;
  std::string out;
};

struct CalibrateCliContext {
  std::string log_level = "info";
  IntrinsicsArgs intrinsics;
  FloorArgs floor;
  /// Set by the chosen subcommand's callback; returns the exit status.
  std::function<int()> action;
};

/// The chessboard's inner corners (COLSxROWS), or why the arguments cannot make a calibration.
Result<cv::Size> check_intrinsics_args(const IntrinsicsArgs& args);
/// Why the arguments cannot make a floor frame, if they cannot.
Result<> check_floor_args(const FloorArgs& args);

/// --log-level, and exactly one subcommand required.
void add_calibrate_options(CLI::App& app, CalibrateCliContext& context);
void add_intrinsics_command(CLI::App& app, CalibrateCliContext& context);
void add_floor_command(CLI::App& app, CalibrateCliContext& context);

/// Sets up logging and runs the action; a bad --log-level is a message and kExitBadInput.
int run_calibrate(CalibrateCliContext& context);

}  // namespace jetswarm::vision
