// Writing a run's report: DIR/trajectories.csv, DIR/metrics.json, DIR/scene.json (what the plots need).
#pragma once

#include <string>

#include "jetswarm/sim/simulator.hpp"

namespace jetswarm::sim {

/// metrics.json's content (SI units; null where a metric does not apply).
std::string metrics_json(const Scenario& sc, const Metrics& m);

/// trajectories.csv's rows a second by default: the plots need no more, and at the control rate a 100-robot
/// run wrote 264-400 MB (issue 34 item 9). 0: every sample (one per control step).
inline constexpr double kDefaultCsvRateHz = 10.0;

/// Writes the three files into dir (created if missing), each through a temporary file and a rename
/// so that a crash never leaves half a report; trajectories.csv at csv_rate_hz rows a second (the metrics
/// come from every sample). Returns an error message, empty on success.
std::string write_report(const std::string& dir, const Scenario& sc, const Result& r,
                         double csv_rate_hz = kDefaultCsvRateHz);

}  // namespace jetswarm::sim
