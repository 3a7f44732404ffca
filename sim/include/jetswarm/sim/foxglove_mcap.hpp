// swarm-sim run --mcap: a simulated run as the Foxglove channels swarm-record writes (docs/FOXGLOVE.md),
// from the bus messages the run stands for: the scenario's obstacles and commands (and its events'), and
// per recorded instant each robot's state and the poses frame (its true poses), at most
// foxglove::kMcapFrameRateHz (the file's frame rate, as swarm-record's).
#pragma once

#include <cstdint>
#include <string>

#include "jetswarm/result.hpp"
#include "jetswarm/sim/simulator.hpp"

namespace jetswarm::sim {

/// Writes `result` of `scenario` to the MCAP file `path`; t = 0 of the run is `start_ns` (ns since the
/// Unix epoch). Returns the number of messages written, or the writer's error naming the file.
jetswarm::Result<std::uint64_t> write_foxglove_mcap(const std::string& path, const Scenario& scenario,
                                                    const Result& result, std::uint64_t start_ns);

}  // namespace jetswarm::sim
