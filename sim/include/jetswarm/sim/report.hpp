// Writing a run's report: DIR/trajectories.csv, DIR/metrics.json, DIR/scene.json (what the plots need).
#pragma once

#include <string>

#include "jetswarm/sim/simulator.hpp"

namespace jetswarm::sim {

/// metrics.json's content (SI units; null where a metric does not apply).
std::string metrics_json(const Scenario& sc, const Metrics& m);

/// Writes the three files into dir (created if missing), each through a temporary file and a rename
/// so that a crash never leaves half a report. Returns an error message, empty on success.
std::string write_report(const std::string& dir, const Scenario& sc, const Result& r);

}  // namespace jetswarm::sim
