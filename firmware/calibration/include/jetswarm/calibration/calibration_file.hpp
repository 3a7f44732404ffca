// The robot's calibration file (default /etc/jetswarm/calibration.toml): what swarm-fw calibrate measured,
// kept apart from the robot's config so that a deploy, which rewrites the config, never overwrites it.
#pragma once

#include <string>

#include "jetswarm/calibration/calibration.hpp"
#include "jetswarm/drivers/wheel_drive.hpp"

namespace jetswarm::calibration {

inline constexpr const char* kDefaultCalibrationPath = "/etc/jetswarm/calibration.toml";

struct CalibrationFile {
  drivers::WheelCalibration left;  // gain_mps_per_duty, dead_band_duty, max_duty (and stop_below_mps if given)
  drivers::WheelCalibration right;
  double left_top_speed_mps = 0.0;
  double right_top_speed_mps = 0.0;
  double half_separation_m = 0.0;  // measured: half the effective wheel separation
};

/// The file's text for a fit; `comment` goes first (who wrote it, when), one "# " line per line.
std::string calibration_toml(const Fit& fit, const std::string& comment);

/// Reads and checks a calibration file. Throws ConfigError "FILE:LINE:COL: left.dead_band_duty: problem":
/// every error names the key.
CalibrationFile load_calibration_file(const std::string& path);
/// Same, from text (tests).
CalibrationFile parse_calibration(const std::string& text, const std::string& source_name);

/// Writes `text` to `path` atomically: PATH.tmp written and fsynced, the previous file kept as PATH.bak, then
/// renamed over PATH. Returns an empty string on success, else what failed (naming the path).
std::string write_calibration_file(const std::string& path, const std::string& text);

/// The whole of swarm-fw calibrate after the rig is set up: runs the programme and, only when it finished and
/// the fit succeeded, writes the file. An interrupted or failed run leaves every file as it was.
/// A failed write is reported in the outcome's error (not ok).
Outcome calibrate_to_file(Rig& rig, const ProgrammeConfig& config, const std::string& path, const std::string& comment);

}  // namespace jetswarm::calibration
