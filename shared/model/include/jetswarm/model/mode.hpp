// A robot's mode as control has it and as its state message carries it (docs/PROTOCOL.md): written once
// for the firmware (what it publishes) and for the simulator's recordings (what a simulated robot would).
#pragma once

#include "jetswarm/bus/messages.hpp"
#include "jetswarm/control/robot.hpp"

namespace jetswarm::model {

bus::Mode to_bus(control::Mode m);

}  // namespace jetswarm::model
