// The dashboard's request bodies (JSON) turned into bus commands: the shape here (fields present,
// of the right type), the rules in jetswarm::checks (the same swarmctl applies), so that nothing
// malformed is ever published.
#pragma once

#include <span>
#include <string>
#include <string_view>

#include "jetswarm/bus/messages.hpp"
#include "jetswarm/checks/commands.hpp"
#include "jetswarm/result.hpp"

namespace jetswarm::dashboard {

/// An HTTP status (4xx) and a message for the operator.
using HttpError = checks::Refusal;

template <class T>
using Checked = jetswarm::Result<T, HttpError>;

using Limits = checks::Limits;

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
/// {"params": {"k_l_per_s": 1.2, ...}}: only jetswarm::model's live parameters, each within its bounds.
Checked<bus::ParamsCmd> parse_params(std::string_view body, const Limits& limits);

}  // namespace jetswarm::dashboard
