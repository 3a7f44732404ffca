// `swarm-fw calibrate`: the wheel calibration programme (jetswarm::calibration) over the bus, with the real
// motor board or the sim board; writes the robot's calibration file (docs/HARDWARE.md).
#pragma once

#include <optional>
#include <string>

#include "jetswarm/calibration/calibration.hpp"
#include "jetswarm/calibration/calibration_file.hpp"
#include "jetswarm/fw/cli.hpp"
#include "jetswarm/fw/run.hpp"

namespace jetswarm::fw {

struct CalibrateArgs {
  std::string out_path;  // default: calibration::kDefaultCalibrationPath
  double area_width_m = 1.0;
  double area_height_m = 1.0;
  std::optional<double> center_x_m;  // default: where the robot starts
  std::optional<double> center_y_m;
  double max_duty = 1.0;
};

/// Runs the programme with the robot of `config` (its id, bus, board and half separation) and writes the
/// file only when it finished. Motors stop at the end, on SIGINT/SIGTERM, an e-stop and every error.
int calibrate_robot(const RunConfig& config, const GlobalOptions& global, const CalibrateArgs& args);

void add_calibrate_command(CLI::App& app, CliContext& context);

/// The calibration `swarm-fw run` uses: the file `configured_path` names ([robot] calibration; an error when
/// it is missing), else calibration::kDefaultCalibrationPath when that exists, else none. Throws ConfigError
/// naming the file and the key.
std::optional<calibration::CalibrationFile> load_run_calibration(
    const std::string& configured_path, const std::string& default_path = calibration::kDefaultCalibrationPath);
/// Both wheels' gain, dead band and max duty (trim 0: the gains hold the difference) and the effective half
/// separation from the file; polarity and the rest of the config stay.
void apply_calibration(const calibration::CalibrationFile& file, RunConfig& config);

}  // namespace jetswarm::fw
