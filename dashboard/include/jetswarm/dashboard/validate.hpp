// The dashboard's request bodies (JSON) checked and turned into bus commands. Everything a robot
// would refuse, and everything the operator most likely did not mean, is refused here with a
// message, so that nothing malformed is ever published.
#pragma once

#include <span>
#include <string>
#include <string_view>

#include "jetswarm/bus/messages.hpp"
#include "jetswarm/bus/result.hpp"

namespace jetswarm::dashboard {

/// An HTTP status (4xx) and a message for the operator.
struct HttpError {
  int status = 400;
  std::string message;
};

template <class T>
using Checked = bus::Result<T, HttpError>;

/// Bounds on what an operator may send (tighter than the protocol's: a lab floor, a JetBot).
struct Limits {
  double max_coordinate_m = 1000.0;  // |x|, |y| of goals and waypoints (docs/PROTOCOL.md)
  double max_speed_mps = 1.0;        // cruise speed of goal and path
  double max_spacing_m = 5.0;        // preset spacing and explicit separations
  double max_gain = 100.0;           // any gain in cmd/params
  std::size_t max_waypoints = 1000;
  double offset_d_m = 0.05;  // the robots' offset point (firmware's offset_d_m), for the preset check
};

/// The gains the firmware accepts in cmd/params (firmware/app/robot_app.cpp), with their lower bound
/// (true: > 0, false: >= 0).
struct GainKey {
  std::string_view key;
  bool strictly_positive;
};
std::span<const GainKey> gain_keys();

/// {"leader": 1, "preset": "triangle", "spacing_m": 0.3}, or {"leader": 1, "followers": [{"id": 2,
/// "law": "lpsi", "leaders": [1], "l_m": [0.15], "psi_rad": 2.4, "frame": "leader"}, {"id": 3, "law":
/// "ll", "leaders": [1, 2], "l_m": [0.15, 0.3], "side": 1}]}. `known_robots`: ids heard on the bus;
/// every id in the command must be one of them. seq is left 0.
Checked<bus::FormationCmd> parse_formation(std::string_view body, std::span<const int> known_robots,
                                           const Limits& limits);
/// {"x_m": 5.8, "y_m": 8.0, "speed_mps": 0.12}.
Checked<bus::GoalCmd> parse_goal(std::string_view body, const Limits& limits);
/// {"waypoints": [[x, y], ...] or [{"x_m": x, "y_m": y}, ...], "speed_mps": 0.12}.
Checked<bus::PathCmd> parse_path(std::string_view body, const Limits& limits);
/// {"params": {"k_l_per_s": 1.2, ...}}: only gain_keys(), each finite and within its bounds.
Checked<bus::ParamsCmd> parse_params(std::string_view body, const Limits& limits);

}  // namespace jetswarm::dashboard
