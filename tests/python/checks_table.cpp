// Prints, as JSON, every bound the operator's checks apply (checks::Limits' defaults, the protocol's bounds,
// cmd/external's and cmd/velocity's, the live-parameter table, the preset names), read from the C++ itself:
// test_checks.py compares the Python API's table (python/jetswarm/checks.py) with it, so the two cannot drift.
#include <cmath>
#include <cstdio>
#include <limits>
#include <nlohmann/json.hpp>

#include "jetswarm/bus/messages.hpp"
#include "jetswarm/checks/commands.hpp"
#include "jetswarm/geometry.hpp"
#include "jetswarm/model/control_config.hpp"
#include "jetswarm/model/formation_command.hpp"

int main() {
  using namespace jetswarm;
  const checks::Limits limits;
  nlohmann::json out;
  out["limits"] = {{"max_coordinate_m", limits.max_coordinate_m},
                   {"max_speed_mps", limits.max_speed_mps},
                   {"max_spacing_m", limits.max_spacing_m},
                   {"max_waypoints", limits.max_waypoints},
                   {"offset_d_m", limits.offset_d_m}};
  out["protocol"] = {{"max_robot_id", std::numeric_limits<decltype(bus::RobotPose::id)>::max()},
                     {"max_robots", bus::kMaxRobots},
                     {"max_string_length", bus::kMaxStringLength},
                     {"max_group_name_length", bus::kMaxGroupNameLength},
                     {"max_psi_rad", 2.0 * kPi}};
  out["external"] = {{"min_command_timeout_s", bus::kMinCommandTimeout_s},
                     {"max_command_timeout_s", bus::kMaxCommandTimeout_s},
                     {"min_si_offset_m", bus::kMinSiOffset_m},
                     {"max_si_offset_m", bus::kMaxSiOffset_m},
                     {"max_velocity_mps", bus::kMaxSpeed_mps},
                     {"max_turn_rate_radps", bus::kMaxTurnRate_radps}};
  nlohmann::json live = nlohmann::json::object();
  for (const auto* k : model::live_keys())
    live[std::string(k->key)] = {{"unit", k->unit},
                                 {"min", k->min},
                                 {"min_open", k->min_open},
                                 {"max", std::isfinite(k->max) ? nlohmann::json(k->max) : nlohmann::json()}};
  out["live_params"] = live;
  out["presets"] = nlohmann::json::array();
  for (const char* p : model::preset_names()) out["presets"].push_back(p);
  std::puts(out.dump(2).c_str());
}
