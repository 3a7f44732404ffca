// jetswarm::model: what a robot's control is configured with, and the one table of its keys.
// Every number and flag of a robot config's [control], [leader] and [safety] tables is one row here
// (name, unit, bounds, whether it is live-tunable, what it is; the default is the field's value in a
// default ControlConfig). The robot's loader and writer (firmware/app/run_config.cpp), the scenario
// loader (sim/scenario), the robot's cmd/params handling, the dashboard's gain inputs, swarmctl's checks
// and docs/CONFIG.md all read this table: a key is added in one place.
#pragma once

#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "jetswarm/config.hpp"
#include "jetswarm/control/formation.hpp"
#include "jetswarm/control/leader.hpp"
#include "jetswarm/control/robot.hpp"

namespace jetswarm::model {

/// Everything a robot's control reads from its configuration.
struct ControlConfig {
  control::RobotParams robot;
  control::LeaderParams leader;
  control::FormationGains gains;
  double rate_hz = 50.0;            // control steps a second (and one more on every new pose)
  double state_min_rate_hz = 10.0;  // the state is published at least this often, and whenever it changes
  double state_max_rate_hz = 20.0;  // ...but for a change of the applied twist alone at most this often
  double watchdog_s = 0.2;          // the wheels stop when the loop has not run for this long
  double forget_robot_s = 5.0;      // a robot no pose named for this long leaves presets and neighbours
};

/// Where a key is written: in a robot's config file, or in a scenario file (which sets the same
/// parameters for every robot it runs, grouped by what they are about).
enum class File { robot, scenario };

/// One number: its table in a robot config and in a scenario ("" = not set by scenarios), key, unit,
/// bounds, whether an operator may change it on running robots (cmd/params), what it is, and its field.
struct NumberKey {
  std::string_view robot_table;     // control, leader or safety
  std::string_view scenario_table;  // robot, avoidance, leader.tracking, leader.goal, formation.gains, safety or ""
  std::string_view key;
  std::string_view unit;  // "" for a ratio
  double min;             // the lowest value accepted ...
  bool min_open;          // ... itself refused (a key that must be > min)
  double max;             // the highest accepted (infinity: no bound)
  bool live;              // tunable through cmd/params (swarmctl gains, the dashboard)
  std::string_view doc;
  double& (*field)(ControlConfig&);

  std::string_view table(File f) const { return f == File::robot ? robot_table : scenario_table; }
};
/// One true/false key.
struct FlagKey {
  std::string_view robot_table;
  std::string_view scenario_table;
  std::string_view key;
  std::string_view doc;
  bool& (*field)(ControlConfig&);

  std::string_view table(File f) const { return f == File::robot ? robot_table : scenario_table; }
};

std::span<const NumberKey> number_keys();
std::span<const FlagKey> flag_keys();
/// The number `key`, or nullptr.
const NumberKey* find_key(std::string_view key);
/// The tables of a robot config the keys live in, in file order.
std::span<const std::string_view> robot_tables();

/// The default of `k`: its field in a default ControlConfig.
double default_of(const NumberKey& k);
bool default_of(const FlagKey& k);

/// Reads the keys that `file` puts in `table` from `t` into `c`, refusing any other key. A robot's and a
/// scenario's [safety] also take `arena_m`; safety_distance_m, when not given, is derived from body_radius_m. The rules
/// between keys of one table (ll_resume_above >= ll_switch_below, at least two bodies apart) are checked here. Throws
/// ConfigError naming the file, line and key.
void load_table(const ConfigNode& t, File file, std::string_view table, ControlConfig& c);

/// "[safety]\nbody_radius_m = 0.07\n...": one robot-config table with every key of it, read back the
/// same by load_table.
std::string write_robot_table(std::string_view table, const ControlConfig& c);

/// docs/CONFIG.md: every key with its unit, default, bounds and place in a scenario file.
std::string config_reference_markdown();

// ---- live parameters (cmd/params) ----

/// The live-tunable keys, in table order (the order the dashboard shows them).
std::vector<const NumberKey*> live_keys();
/// Why `value` is not allowed for the live key `name` ("k_l_per_s = 1e+308 not in (0, 10] 1/s",
/// "unknown parameter 'x' (known: ...)"), or nullopt when it is. Non-finite values are never allowed.
std::optional<std::string> refuse_live_param(std::string_view name, double value);

}  // namespace jetswarm::model
