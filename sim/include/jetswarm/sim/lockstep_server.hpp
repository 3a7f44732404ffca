// swarm-sim lockstep: the lock-step simulator (lockstep.hpp) served over ZeroMQ REP (protocol in lockstep_server.cpp).
#pragma once

#include <string>

#include "jetswarm/sim/scenario.hpp"

namespace jetswarm::sim {

/// Binds a REP socket at `bind` (e.g. tcp://127.0.0.1:*), prints "endpoint EP", and serves step requests until
/// a close request (exit 0), a stop signal (0) or `idle_timeout_s` without a request (1).
int serve_lockstep(const Scenario& scenario, const std::string& bind, double idle_timeout_s);

}  // namespace jetswarm::sim
