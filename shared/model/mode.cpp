#include "jetswarm/model/mode.hpp"

namespace jetswarm::model {

bus::Mode to_bus(control::Mode m) {
  switch (m) {
    case control::Mode::Idle: return bus::Mode::idle;
    case control::Mode::Tracking: return bus::Mode::tracking;
    case control::Mode::GoingToGoal: return bus::Mode::going_to_goal;
    case control::Mode::Avoiding: return bus::Mode::avoiding;
    case control::Mode::GoalReached: return bus::Mode::goal_reached;
    case control::Mode::Unreachable: return bus::Mode::unreachable;
    case control::Mode::Formation: return bus::Mode::formation;
    case control::Mode::FormationFallback: return bus::Mode::formation_fallback;
    case control::Mode::Stale: return bus::Mode::stale;
    case control::Mode::Estop: return bus::Mode::estop;
    case control::Mode::External: return bus::Mode::external;
    case control::Mode::ExternalWaiting: return bus::Mode::external_waiting;
  }
  return bus::Mode::idle;
}

}  // namespace jetswarm::model
