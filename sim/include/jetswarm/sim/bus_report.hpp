// A run's report from what crossed the bus (a recording): the world's truth (sim/truth) or, for real
// robots, the camera's poses, each robot's state (mode, applied command), and the scenario's formation.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "jetswarm/sim/simulator.hpp"

namespace jetswarm::sim {

/// One message as recorded: topic, receive time and payload.
struct BusRecord {
  std::string topic;
  std::uint64_t log_time_ns = 0;
  std::vector<std::uint8_t> payload;
};

/// Samples (one per pose frame) for Simulator's metrics and report: poses from sim/truth when the
/// recording has them (the world's truth), else from `poses` (the camera: its noise is in the figures).
/// Modes and applied commands come from state/<id>/; robots that never published stay idle.
std::vector<Sample> samples_from_bus(const Scenario& sc, const std::vector<BusRecord>& records);

/// Each robot's group as its last recorded state confirmed it (docs/PROTOCOL.md 4a; nullopt: in no group).
std::map<int, std::optional<std::string>> groups_from_bus(const std::vector<BusRecord>& records);
/// Where the recorded groups differ from the scenario's [[groups]], one line per robot of the scenario's
/// groups: the run was not the scenario's (`swarm-sim report` warns with these).
std::vector<std::string> group_mismatches(const Scenario& sc, const std::map<int, std::optional<std::string>>& on_bus);

}  // namespace jetswarm::sim
