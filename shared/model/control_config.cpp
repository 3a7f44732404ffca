#include "jetswarm/model/control_config.hpp"

#include <fmt/format.h>

#include <array>
#include <cmath>
#include <limits>

#include "jetswarm/control/safety.hpp"

namespace jetswarm::model {

namespace {

constexpr double kNoMax = std::numeric_limits<double>::infinity();
// The largest timeout that stops the wheels (pose_timeout_s, leader_timeout_s, max_prediction_s,
// watchdog_s): a huge value (1e300) would switch a stop off.
constexpr double kMaxStop = 2.0;
// The formation gains' upper bounds (DESIGN 3.2, docs/CONTROL.md). Above 10 1/s a 0.1 m error already
// asks for 1 m/s, ten times a JetBot's top speed: the follower would only bang between the wheel
// limits. The integral gains stay below 5 1/s^2 for the same reason (their output is clamped too).
constexpr double kMaxGain = 10.0;
constexpr double kMaxIntegralGain = 5.0;
// A JetBot's wheels make 0.4-0.6 m/s at full PWM (DESIGN 5); 2 m/s leaves room for faster motors. 1e6 was
// accepted: it switched the wheel limit off and made the pose gate (v dt) and the neighbour radius
// (2 v (max_prediction_s + pose_timeout_s)) accept any jump and read every robot.
constexpr double kMaxWheelSpeed_mps = 2.0;
constexpr bool kLive = true;
constexpr bool kFixed = false;

// FIELD(path): the accessor of one ControlConfig field for the table (a function pointer, no capture).
#define FIELD(path) [](ControlConfig& c) -> double& { return c.path; }
#define FLAG(path) [](ControlConfig& c) -> bool& { return c.path; }

// The one table. Order is the order of the written file and of docs/CONFIG.md.
constexpr NumberKey kNumbers[] = {
    {"control", "", "rate_hz", "Hz", 0, true, 1000, kFixed, "control steps a second (one more on every new pose)",
     FIELD(rate_hz)},
    {"control", "", "state_min_rate_hz", "Hz", 10, false, kNoMax, kFixed,
     "the state is published at least this often, and whenever it changes (followers need 10)",
     FIELD(state_min_rate_hz)},
    {"control", "", "state_max_rate_hz", "Hz", 10, false, kNoMax, kFixed,
     "a change of the applied twist alone publishes the state at most this often (the simulator's 20 Hz); a mode, "
     "command, error or group change at once",
     FIELD(state_max_rate_hz)},
    {"control", "", "watchdog_s", "s", 0, true, kMaxStop, kFixed,
     "the wheels stop when the loop has not run for this long", FIELD(watchdog_s)},
    {"control", "robot", "half_separation_m", "m", 0, true, kNoMax, kFixed,
     "half the wheel separation: r in V_L = v - w r", FIELD(robot.half_separation_m)},
    {"control", "robot", "max_wheel_speed_mps", "m/s", 0, true, kMaxWheelSpeed_mps, kFixed,
     "the wheels' top speed; commands are scaled below it", FIELD(robot.max_wheel_speed_mps)},
    {"control", "robot", "offset_d_m", "m", 0, true, kNoMax, kFixed, "a follower's offset point P = p + d e(theta)",
     FIELD(robot.offset_d_m)},
    {"control", "robot", "pose_timeout_s", "s", 0, true, kMaxStop, kFixed,
     "own pose older than this: stop (the stale stop)", FIELD(robot.pose_timeout_s)},
    {"control", "robot", "leader_timeout_s", "s", 0, true, kMaxStop, kFixed,
     "a leader's pose or state older than this: stop", FIELD(robot.leader_timeout_s)},
    {"control", "robot", "max_prediction_s", "s", 0, false, kMaxStop, kFixed,
     "poses are predicted through gaps up to this", FIELD(robot.max_prediction_s)},
    {"control", "robot", "formation_turn_share", "", 0, true, 1, kFixed,
     "a leader turns at most this share of the wheels' top speed over its farthest follower's distance",
     FIELD(robot.formation_turn_share)},
    {"control", "robot", "turn_wheel_floor_factor", "", 0, false, 10, kFixed,
     "a turning leader keeps a wheel at this multiple of the drive's stop_below_mps, on an arc if need be; 0 = off",
     FIELD(robot.turn_wheel_floor_factor)},
    {"control", "robot", "stall_after_s", "s", 0, true, kNoMax, kFixed,
     "a leader whose law drives it and whose camera pose shows no progress for this long is stalled (and recovers)",
     FIELD(robot.stall.after_s)},
    {"control", "robot", "yield_range_m", "m", 0, false, kNoMax, kFixed,
     "a group's leader yields to the robots of groups whose names sort first within this distance "
     "(docs/CONTROL.md, groups that meet); 0 = off",
     FIELD(robot.yield.range_m)},
    {"control", "robot", "yield_margin_m", "m", 0, false, kNoMax, kFixed,
     "... keeping this much between its formation and their bodies", FIELD(robot.yield.margin_m)},
    {"control", "robot", "yield_horizon_s", "s", 0, true, kNoMax, kFixed,
     "... predicting their straight-line motion this far ahead", FIELD(robot.yield.horizon_s)},
    {"control", "robot", "wheel_bias_gain_per_s", "1/s", 0, false, 2, kFixed,
     "how fast the online wheel-bias estimate learns (the yaw the wheels add per metre); 0 = off",
     FIELD(robot.wheel_bias.gain_per_s)},
    {"control", "", "forget_robot_s", "s", 0, true, 3600, kFixed, "a robot no pose named for this long leaves presets",
     FIELD(forget_robot_s)},
    {"control", "formation.gains", "k_l_per_s", "1/s", 0, true, kMaxGain, kLive, "formation gain on the distance l",
     FIELD(gains.k_l_per_s)},
    {"control", "formation.gains", "k_psi_per_s", "1/s", 0, true, kMaxGain, kLive, "formation gain on the bearing psi",
     FIELD(gains.k_psi_per_s)},
    {"control", "formation.gains", "ki_l_per_s2", "1/s^2", 0, false, kMaxIntegralGain, kLive,
     "integral gain on l against wheel bias; 0 = the paper's law", FIELD(gains.ki_l_per_s2)},
    {"control", "formation.gains", "ki_psi_per_s2", "1/s^2", 0, false, kMaxIntegralGain, kLive,
     "integral gain on psi; 0 = the paper's law", FIELD(gains.ki_psi_per_s2)},
    {"control", "formation.gains", "integral_limit_l_mps", "m/s", 0, false, kNoMax, kFixed,
     "the integral term on l is clamped here", FIELD(gains.integral_limit_l_mps)},
    {"control", "formation.gains", "integral_limit_psi_radps", "rad/s", 0, false, kNoMax, kFixed,
     "the integral term on psi is clamped here", FIELD(gains.integral_limit_psi_radps)},
    {"control", "formation.gains", "ll_switch_below", "", 0, true, kNoMax, kFixed,
     "an l-l follower hands over to l-psi where abs(S) falls below this", FIELD(gains.ll_switch_below)},
    {"control", "formation.gains", "ll_resume_above", "", 0, true, kNoMax, kFixed,
     "... and takes over again above this (>= ll_switch_below)", FIELD(gains.ll_resume_above)},
    {"control", "avoidance", "robot_radius_m", "m", 0, true, kNoMax, kFixed,
     "the limit cycle's r_robot (the avoidance radius)", FIELD(leader.avoidance.robot_radius_m)},
    {"control", "avoidance", "delta_m", "m", 0, false, kNoMax, kFixed,
     "the limit cycle's delta: clearance beyond robot + obstacle", FIELD(leader.avoidance.delta_m)},
    {"leader", "leader.tracking", "k1_per_s", "1/s", 0, true, kNoMax, kFixed, "path tracking gain k1 (along the path)",
     FIELD(leader.tracking.k1_per_s)},
    {"leader", "leader.tracking", "k2_per_m2", "1/m^2", 0, true, kNoMax, kFixed,
     "path tracking gain k2 (across the path)", FIELD(leader.tracking.k2_per_m2)},
    {"leader", "leader.tracking", "k3_per_m", "1/m", 0, true, kNoMax, kFixed, "path tracking gain k3 (heading)",
     FIELD(leader.tracking.k3_per_m)},
    {"leader", "leader.goal", "k_rho_per_s", "1/s", 0, true, kNoMax, kFixed,
     "go-to-goal speed taper: v = min(v_nominal, k_rho rho)", FIELD(leader.goal.k_rho_per_s)},
    {"leader", "leader.goal", "k_alpha_per_s", "1/s", 0, true, kNoMax, kFixed, "go-to-goal heading gain (> k_rho)",
     FIELD(leader.goal.k_alpha_per_s)},
    {"leader", "leader.goal", "tolerance_m", "m", 0, true, kNoMax, kFixed, "the goal is reached inside this distance",
     FIELD(leader.goal.tolerance_m)},
    {"leader", "avoidance", "k_mu", "", 0, true, kNoMax, kFixed,
     "limit cycle mu = k_mu / r_v^2 (k_mu = r_v^2 is the paper's mu = 1)", FIELD(leader.avoidance.k_mu)},
    {"leader", "avoidance", "entry_margin_m", "m", 0, false, kNoMax, kFixed,
     "the orbit is entered this much early (turning, latency)", FIELD(leader.avoidance.entry_margin_m)},
    {"leader", "avoidance", "lookahead_m", "m", 0, true, kNoMax, kFixed,
     "obstacles farther than this along the path are ignored", FIELD(leader.avoidance.lookahead_m)},
    {"leader", "avoidance", "reentry_margin_m", "m", 0, false, kNoMax, kFixed,
     "an obstacle just left is re-entered only this far inside", FIELD(leader.avoidance.reentry_margin_m)},
    // A scenario's bodies are its top-level body_radius_m: the world's geometry and every robot's.
    {"safety", "", "body_radius_m", "m", 0, true, kNoMax, kFixed,
     "kept from obstacle bodies, the arena's walls and other robots", FIELD(robot.safety.body_radius_m)},
    {"safety", "safety", "safety_distance_m", "m", 0, true, kNoMax, kFixed,
     "centre-to-centre distance kept from other robots; default 2 body_radius_m + 2 cm, never below 2 bodies",
     FIELD(robot.safety.safety_distance_m)},
    {"safety", "safety", "obstacle_margin_m", "m", 0, false, kNoMax, kFixed, "extra clearance from obstacle bodies",
     FIELD(robot.safety.obstacle_margin_m)},
    {"safety", "safety", "barrier_gain", "1/s", 0, true, kNoMax, kFixed, "the safety filter's barrier gain",
     FIELD(robot.safety.barrier_gain)},
    {"safety", "safety", "range_m", "m", 0, true, kNoMax, kFixed,
     "neighbours and obstacles farther than this are ignored", FIELD(robot.safety.range_m)},
    {"safety", "safety", "projection_d_m", "m", 0, true, kNoMax, kFixed, "the filter's look-ahead point",
     FIELD(robot.safety.projection_d_m)},
    {"safety", "safety", "stall_time_s", "s", 0, true, kNoMax, kFixed,
     "infeasible this long while asked to move: steer aside", FIELD(robot.safety.stall_time_s)},
    {"safety", "safety", "recover_time_s", "s", 0, true, kNoMax, kFixed, "... for this long",
     FIELD(robot.safety.recover_time_s)},
};
constexpr FlagKey kFlags[] = {
    {"leader", "avoidance", "formation_footprint",
     "the leader's orbit is widened by the formation's footprint (ours; off = the paper)",
     FLAG(leader.avoidance.use_formation_footprint)},
    {"safety", "safety", "enabled", "the safety filter (collision avoidance between robots, obstacles and the arena)",
     FLAG(robot.safety.enabled)},
};
#undef FIELD
#undef FLAG

constexpr std::array<std::string_view, 3> kRobotTables{"control", "leader", "safety"};
// The one key of [safety] that is not a number or a flag (in both files).
constexpr std::string_view kArenaKey = "arena_m";

std::string number_text(double v) {
  std::string s = fmt::format("{}", v);  // the shortest text that reads back the same double
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

bool accepts(const NumberKey& k, double v) {
  return std::isfinite(v) && (k.min_open ? v > k.min : v >= k.min) && v <= k.max;
}

std::string interval(const NumberKey& k) {
  return fmt::format("{}{:.6g}, {:.6g}]", k.min_open ? "(" : "[", k.min, k.max);
}

std::string live_names() {
  std::string list;
  for (const auto* k : live_keys()) list += (list.empty() ? "" : ", ") + std::string(k->key);
  return list;
}

// "> 0, <= 10": the accepted values of `k` as docs/CONFIG.md writes them.
std::string bounds_text(const NumberKey& k) {
  std::string text = fmt::format("{} {}", k.min_open ? ">" : ">=", k.min);
  if (std::isfinite(k.max)) text += fmt::format(", <= {}", k.max);
  return text;
}

// The keys that `file` puts in `table`.
std::vector<std::string_view> keys_of(File file, std::string_view table) {
  std::vector<std::string_view> keys;
  for (const auto& k : kNumbers)
    if (k.table(file) == table) keys.push_back(k.key);
  for (const auto& k : kFlags)
    if (k.table(file) == table) keys.push_back(k.key);
  if (table == "safety") keys.push_back(kArenaKey);
  return keys;
}

// The checks between keys, once the keys of `table` are read from `t`.
void check_table(const ConfigNode& t, File file, std::string_view table, ControlConfig& c) {
  const auto holds = [&](std::string_view key) { return find_key(key)->table(file) == table; };
  if (holds("ll_resume_above") && c.gains.ll_resume_above < c.gains.ll_switch_below)
    t.fail("ll_resume_above", "must be >= ll_switch_below (hysteresis)");
  if (!holds("safety_distance_m")) return;
  auto& safety = c.robot.safety;
  // Derived from the bodies unless given, and refused below two bodies.
  if (!t.has("safety_distance_m")) safety.safety_distance_m = control::default_safety_distance_m(safety.body_radius_m);
  if (const auto a = t.optional_numbers(kArenaKey, 4)) {
    if (!((*a)[2] > (*a)[0]) || !((*a)[3] > (*a)[1])) t.fail(kArenaKey, "must be [x_min, y_min, x_max, y_max]");
    safety.arena = control::Arena{{(*a)[0], (*a)[1]}, {(*a)[2], (*a)[3]}};
  }
  if (const auto ok = control::check_safety_params(safety); !ok) t.fail("safety_distance_m", ok.error().message);
}

}  // namespace

std::span<const NumberKey> number_keys() { return kNumbers; }
std::span<const FlagKey> flag_keys() { return kFlags; }
const NumberKey* find_key(std::string_view key) {
  for (const auto& k : kNumbers)
    if (k.key == key) return &k;
  return nullptr;
}
std::span<const std::string_view> robot_tables() { return kRobotTables; }

double default_of(const NumberKey& k) {
  ControlConfig defaults;
  return k.field(defaults);
}
bool default_of(const FlagKey& k) {
  ControlConfig defaults;
  return k.field(defaults);
}

void load_table(const ConfigNode& t, File file, std::string_view table, ControlConfig& c) {
  t.allow_only(keys_of(file, table));
  for (const auto& k : kNumbers) {
    if (k.table(file) != table || !t.has(k.key)) continue;
    const double v = t.number(k.key);  // finite, or a ConfigError
    if (!accepts(k, v))
      t.fail(k.key, v > k.max ? fmt::format("must be at most {} ({})", k.max, k.unit)
                              : fmt::format("must be {}, got {}", bounds_text(k), v));
    k.field(c) = v;
  }
  for (const auto& k : kFlags)
    if (k.table(file) == table) k.field(c) = t.boolean(k.key, k.field(c));
  check_table(t, file, table, c);
}

std::string write_robot_table(std::string_view table, const ControlConfig& config) {
  ControlConfig c = config;  // the accessors take a mutable config
  std::string out = fmt::format("[{}]\n", table);
  for (const auto& k : kNumbers)
    if (k.robot_table == table) out += fmt::format("{} = {}\n", k.key, number_text(k.field(c)));
  for (const auto& k : kFlags)
    if (k.robot_table == table) out += fmt::format("{} = {}\n", k.key, k.field(c) ? "true" : "false");
  if (table == "safety" && c.robot.safety.arena) {
    const auto& a = *c.robot.safety.arena;
    out += fmt::format("{} = [{}, {}, {}, {}]\n", kArenaKey, number_text(a.min_m.x()), number_text(a.min_m.y()),
                       number_text(a.max_m.x()), number_text(a.max_m.y()));
  }
  return out;
}

std::string config_reference_markdown() {
  const auto in_scenario = [](std::string_view t) { return t.empty() ? std::string("-") : fmt::format("`[{}]`", t); };
  std::string out =
      "# Robot config keys\n\n"
      "<!-- Generated by `swarm-fw config-reference` from the key table in shared/model/control_config.cpp; "
      "tests/model checks that this file is current. Do not edit by hand. -->\n\n"
      "Every key of the `[control]`, `[leader]` and `[safety]` tables of a robot's config "
      "(firmware/app/robot.example.toml). A key that is not listed is refused, naming file, line and key; "
      "a missing key takes its default. `[robot]`, `[bus]` and `[board]` are described in docs/HARDWARE.md "
      "and docs/DEPLOY.md. `swarm-sim world` writes its robots' files with every key below.\n\n"
      "A scenario (docs/SCENARIOS.md) sets the same keys for every robot it runs, in the table the "
      "`scenario` column names (`-`: set by the simulator itself; a scenario's bodies are its top-level "
      "`body_radius_m`, its control rate `[timing] control_rate_hz`). Keys marked live can also be changed "
      "on running robots (`swarmctl gains`, the dashboard).\n";
  for (const auto table : kRobotTables) {
    out += fmt::format(
        "\n## [{}]\n\n| key | unit | default | accepted | scenario | what |\n|---|---|---|---|---|---|\n", table);
    for (const auto& k : kNumbers)
      if (k.robot_table == table)
        out += fmt::format("| `{}` | {} | {} | {} | {} | {}{} |\n", k.key, k.unit.empty() ? "-" : k.unit,
                           number_text(default_of(k)), bounds_text(k), in_scenario(k.scenario_table), k.doc,
                           k.live ? " (live)" : "");
    for (const auto& k : kFlags)
      if (k.robot_table == table)
        out += fmt::format("| `{}` | - | {} | true, false | {} | {} |\n", k.key, default_of(k) ? "true" : "false",
                           in_scenario(k.scenario_table), k.doc);
    if (table == "safety")
      out += fmt::format(
          "| `{}` | m | none | [x_min, y_min, x_max, y_max] | `[safety]` | the arena the robots keep inside |\n",
          kArenaKey);
  }
  return out;
}

std::vector<const NumberKey*> live_keys() {
  std::vector<const NumberKey*> keys;
  for (const auto& k : kNumbers)
    if (k.live) keys.push_back(&k);
  return keys;
}

std::optional<std::string> refuse_live_param(std::string_view name, double value) {
  for (const auto* k : live_keys()) {
    if (k->key != name) continue;
    if (accepts(*k, value)) return std::nullopt;
    return fmt::format("{} = {:.6g} not in {} {}", name, value, interval(*k), k->unit);
  }
  return fmt::format("unknown parameter '{}' (known: {})", name, live_names());
}

}  // namespace jetswarm::model
