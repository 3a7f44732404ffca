// The live-tunable parameters: what an operator may change on running robots through cmd/params.
// One table (name, unit, default, bounds) read by the robot (apply_params refuses what it does not
// allow), the dashboard (its gain list and checks, served to the page as /api/params-table) and
// swarmctl. The first step of jetswarm::model (issue 17): the rest of a robot's configuration keys
// will join this table.
#pragma once

#include <optional>
#include <span>
#include <string>
#include <string_view>

namespace jetswarm::model {

struct LiveParam {
  std::string_view name;  // the key in cmd/params and in a robot config's [formation] table
  std::string_view unit;
  std::string_view doc;
  double default_value;  // the same as control::FormationGains' (tests/model checks it)
  double min;
  bool min_open;  // true: value > min; false: value >= min
  double max;     // value <= max
};

/// Every live-tunable parameter, in the order the page shows them.
std::span<const LiveParam> live_params();

/// The entry for `name`, or nullptr.
const LiveParam* find_live_param(std::string_view name);

/// Why `value` is not allowed for `name` ("k_l_per_s = 1e+308 not in (0, 10] 1/s", "unknown parameter
/// 'x' (known: ...)"), or nullopt when it is. Non-finite values are never allowed.
std::optional<std::string> refuse_live_param(std::string_view name, double value);

/// "(0, 10]": the allowed interval of `p`, for messages.
std::string interval(const LiveParam& p);

/// The names, comma-separated, for messages.
std::string live_param_names();

}  // namespace jetswarm::model
