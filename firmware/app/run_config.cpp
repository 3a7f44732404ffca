#include "jetswarm/fw/run_config.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <set>
#include <vector>

#include "jetswarm/bus/curve.hpp"
#include "jetswarm/config.hpp"
#include "jetswarm/control/safety.hpp"

namespace jetswarm::fw {

namespace {

constexpr double kNoMax = std::numeric_limits<double>::infinity();

// FIELD(path): the accessor of one RunConfig field for the table (a function pointer, no capture).
#define FIELD(path) [](RunConfig& c) -> double& { return c.path; }
#define FLAG(path) [](RunConfig& c) -> bool& { return c.path; }

// The one table. Order is the order of the written file and of docs/CONFIG.md.
constexpr NumberKey kNumbers[] = {
    {"control", "rate_hz", "Hz", 0, true, 1000, "control steps a second (one more on every new pose)",
     FIELD(control_rate_hz)},
    {"control", "state_min_rate_hz", "Hz", 10, false, kNoMax,
     "the state is published at least this often, and whenever it changes (followers need 10)",
     FIELD(app.state_min_rate_hz)},
    {"control", "watchdog_s", "s", 0, true, kMaxStopTimeout_s,
     "the wheels stop when the loop has not run for this long", FIELD(watchdog_s)},
    {"control", "half_separation_m", "m", 0, true, kNoMax, "half the wheel separation: r in V_L = v - w r",
     FIELD(app.robot.half_separation_m)},
    {"control", "max_wheel_speed_mps", "m/s", 0, true, kNoMax, "the wheels' top speed; commands are scaled below it",
     FIELD(app.robot.max_wheel_speed_mps)},
    {"control", "offset_d_m", "m", 0, true, kNoMax, "a follower's offset point P = p + d e(theta)",
     FIELD(app.robot.offset_d_m)},
    {"control", "pose_timeout_s", "s", 0, true, kMaxStopTimeout_s, "own pose older than this: stop (the stale stop)",
     FIELD(app.robot.pose_timeout_s)},
    {"control", "leader_timeout_s", "s", 0, true, kMaxStopTimeout_s, "a leader's pose or state older than this: stop",
     FIELD(app.robot.leader_timeout_s)},
    {"control", "max_prediction_s", "s", 0, false, kMaxStopTimeout_s, "poses are predicted through gaps up to this",
     FIELD(app.robot.max_prediction_s)},
    {"control", "forget_robot_s", "s", 0, true, 3600, "a robot no pose named for this long leaves presets",
     FIELD(app.forget_robot_s)},
    {"control", "k_l_per_s", "1/s", 0, true, kNoMax, "formation gain on the distance l (live: swarmctl gains)",
     FIELD(app.gains.k_l_per_s)},
    {"control", "k_psi_per_s", "1/s", 0, true, kNoMax, "formation gain on the bearing psi (live)",
     FIELD(app.gains.k_psi_per_s)},
    {"control", "ki_l_per_s2", "1/s^2", 0, false, kNoMax, "integral gain on l against wheel bias; 0 = the paper's law",
     FIELD(app.gains.ki_l_per_s2)},
    {"control", "ki_psi_per_s2", "1/s^2", 0, false, kNoMax, "integral gain on psi; 0 = the paper's law",
     FIELD(app.gains.ki_psi_per_s2)},
    {"control", "integral_limit_l_mps", "m/s", 0, false, kNoMax, "the integral term on l is clamped here",
     FIELD(app.gains.integral_limit_l_mps)},
    {"control", "integral_limit_psi_radps", "rad/s", 0, false, kNoMax, "the integral term on psi is clamped here",
     FIELD(app.gains.integral_limit_psi_radps)},
    {"control", "ll_switch_below", "", 0, true, kNoMax,
     "an l-l follower hands over to l-psi where abs(S) falls below this", FIELD(app.gains.ll_switch_below)},
    {"control", "ll_resume_above", "", 0, true, kNoMax, "... and takes over again above this (>= ll_switch_below)",
     FIELD(app.gains.ll_resume_above)},
    {"control", "robot_radius_m", "m", 0, true, kNoMax, "the limit cycle's r_robot (the avoidance radius)",
     FIELD(app.leader.avoidance.robot_radius_m)},
    {"control", "delta_m", "m", 0, false, kNoMax, "the limit cycle's delta: clearance beyond robot + obstacle",
     FIELD(app.leader.avoidance.delta_m)},
    {"leader", "k1_per_s", "1/s", 0, true, kNoMax, "path tracking gain k1 (along the path)",
     FIELD(app.leader.tracking.k1_per_s)},
    {"leader", "k2_per_m2", "1/m^2", 0, true, kNoMax, "path tracking gain k2 (across the path)",
     FIELD(app.leader.tracking.k2_per_m2)},
    {"leader", "k3_per_m", "1/m", 0, true, kNoMax, "path tracking gain k3 (heading)",
     FIELD(app.leader.tracking.k3_per_m)},
    {"leader", "k_rho_per_s", "1/s", 0, true, kNoMax, "go-to-goal speed taper: v = min(v_nominal, k_rho rho)",
     FIELD(app.leader.goal.k_rho_per_s)},
    {"leader", "k_alpha_per_s", "1/s", 0, true, kNoMax, "go-to-goal heading gain (> k_rho)",
     FIELD(app.leader.goal.k_alpha_per_s)},
    {"leader", "tolerance_m", "m", 0, true, kNoMax, "the goal is reached inside this distance",
     FIELD(app.leader.goal.tolerance_m)},
    {"leader", "k_mu", "", 0, true, kNoMax, "limit cycle mu = k_mu / r_v^2 (k_mu = r_v^2 is the paper's mu = 1)",
     FIELD(app.leader.avoidance.k_mu)},
    {"leader", "entry_margin_m", "m", 0, false, kNoMax, "the orbit is entered this much early (turning, latency)",
     FIELD(app.leader.avoidance.entry_margin_m)},
    {"leader", "lookahead_m", "m", 0, true, kNoMax, "obstacles farther than this along the path are ignored",
     FIELD(app.leader.avoidance.lookahead_m)},
    {"leader", "reentry_margin_m", "m", 0, false, kNoMax, "an obstacle just left is re-entered only this far inside",
     FIELD(app.leader.avoidance.reentry_margin_m)},
    {"safety", "body_radius_m", "m", 0, true, kNoMax, "kept from obstacle bodies, the arena's walls and other robots",
     FIELD(app.robot.safety.body_radius_m)},
    {"safety", "safety_distance_m", "m", 0, true, kNoMax,
     "centre-to-centre distance kept from other robots; default 2 body_radius_m + 2 cm, never below 2 bodies",
     FIELD(app.robot.safety.safety_distance_m)},
    {"safety", "obstacle_margin_m", "m", 0, false, kNoMax, "extra clearance from obstacle bodies",
     FIELD(app.robot.safety.obstacle_margin_m)},
    {"safety", "barrier_gain", "1/s", 0, true, kNoMax, "the safety filter's barrier gain",
     FIELD(app.robot.safety.barrier_gain)},
    {"safety", "range_m", "m", 0, true, kNoMax, "neighbours and obstacles farther than this are ignored",
     FIELD(app.robot.safety.range_m)},
    {"safety", "projection_d_m", "m", 0, true, kNoMax, "the filter's look-ahead point",
     FIELD(app.robot.safety.projection_d_m)},
    {"safety", "stall_time_s", "s", 0, true, kNoMax, "infeasible this long while asked to move: steer aside",
     FIELD(app.robot.safety.stall_time_s)},
    {"safety", "recover_time_s", "s", 0, true, kNoMax, "... for this long", FIELD(app.robot.safety.recover_time_s)},
};
constexpr FlagKey kFlags[] = {
    {"leader", "formation_footprint",
     "the leader's orbit is widened by the formation's footprint (ours; off = the paper)",
     FLAG(app.leader.avoidance.use_formation_footprint)},
    {"safety", "enabled", "the safety filter (collision avoidance between robots, obstacles and the arena)",
     FLAG(app.robot.safety.enabled)},
};
#undef FIELD
#undef FLAG

constexpr std::string_view kTables[] = {"control", "leader", "safety"};
// Keys of those tables that are not one number or flag.
constexpr std::string_view kArenaKey = "arena_m";

std::string bounds_text(const NumberKey& k) {
  std::string text = fmt::format("{} {}", k.min_open ? ">" : ">=", k.min);
  if (std::isfinite(k.max)) text += fmt::format(", <= {}", k.max);
  return text;
}

std::string number_text(double v) {
  std::string s = fmt::format("{}", v);  // the shortest text that reads back the same double
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

std::optional<bus::CurveClientKeys> load_curve(const ConfigNode& b) {
  if (!b.has("curve_secret_key_file")) return std::nullopt;
  bus::CurveClientKeys keys;
  const auto secret = bus::read_key_file(b.string("curve_secret_key_file"));
  if (!secret) b.fail("curve_secret_key_file", secret.error().message);
  keys.secret_z85 = secret.value();
  const auto pub = bus::public_key_of(keys.secret_z85);
  if (!pub) b.fail("curve_secret_key_file", pub.error().message);
  keys.public_z85 = pub.value();
  const auto server = bus::read_key_file(b.string("curve_server_public_key_file"));
  if (!server) b.fail("curve_server_public_key_file", server.error().message);
  keys.server_public_z85 = server.value();
  return keys;
}

void load_table(const ConfigNode& t, std::string_view table, RunConfig& c) {
  std::vector<std::string_view> allowed;
  for (const auto& k : kNumbers)
    if (k.table == table) allowed.push_back(k.key);
  for (const auto& k : kFlags)
    if (k.table == table) allowed.push_back(k.key);
  if (table == "safety") allowed.push_back(kArenaKey);
  t.allow_only(allowed);
  for (const auto& k : kNumbers) {
    if (k.table != table || !t.has(k.key)) continue;
    const double v = t.number(k.key);  // finite, or a ConfigError
    if (k.min_open ? !(v > k.min) : !(v >= k.min)) t.fail(k.key, fmt::format("must be {}, got {}", bounds_text(k), v));
    if (v > k.max) t.fail(k.key, fmt::format("must be at most {} ({})", k.max, k.unit));
    k.field(c) = v;
  }
  for (const auto& k : kFlags)
    if (k.table == table) k.field(c) = t.boolean(k.key, k.field(c));
}

RunConfig from_root(const ConfigNode& root) {
  // No [formation]: the operator sets formations on the bus (swarmctl formation); the formation gains
  // are [control] keys. A table nothing reads must not be accepted as if it did something.
  root.allow_only({"robot", "bus", "control", "leader", "safety", "board"});
  RunConfig c;
  const ConfigNode r = root.table("robot");
  r.allow_only({"id", "clock", "calibration"});
  c.calibration_path = r.string("calibration", "");
  const auto id = r.integer("id");
  if (id < 0 || id > 65535) r.fail("id", "robot ids are 0..65535, got " + std::to_string(id));
  c.app.id = static_cast<int>(id);
  const std::string clock = r.string("clock", "shared");
  if (clock != "shared" && clock != "estimate")
    r.fail("clock", "must be \"shared\" (one host) or \"estimate\" (camera PC's clock estimated from the stream)");
  c.app.clock = clock == "estimate" ? ClockSync::Mode::estimate : ClockSync::Mode::shared;

  if (const auto b = root.find_table("bus")) {
    b->allow_only({"frontend", "backend", "wheels_endpoint", "curve_secret_key_file", "curve_server_public_key_file"});
    c.frontend = b->string("frontend", c.frontend);
    c.backend = b->string("backend", c.backend);
    c.wheels_endpoint = b->string("wheels_endpoint", "");
    c.curve = load_curve(*b);
  }
  for (const auto table : kTables)
    if (const auto t = root.find_table(table)) load_table(*t, table, c);

  auto& g = c.app.gains;
  if (g.ll_resume_above < g.ll_switch_below)
    root.table("control").fail("ll_resume_above", "must be >= ll_switch_below (hysteresis)");
  auto& safety = c.app.robot.safety;
  if (const auto s = root.find_table("safety")) {
    // Derived from the bodies unless given, and refused below two bodies: the same rule as a scenario's.
    if (!s->has("safety_distance_m"))
      safety.safety_distance_m = control::default_safety_distance_m(safety.body_radius_m);
    if (const auto a = s->optional_numbers(kArenaKey, 4)) {
      if (!((*a)[2] > (*a)[0]) || !((*a)[3] > (*a)[1])) s->fail(kArenaKey, "must be [x_min, y_min, x_max, y_max]");
      safety.arena = control::Arena{{(*a)[0], (*a)[1]}, {(*a)[2], (*a)[3]}};
    }
    if (const auto ok = control::check_safety_params(safety); !ok) s->fail("safety_distance_m", ok.error().message);
  }
  if (const auto b = root.find_table("board")) c.board = load_board_config(*b);
  return c;
}

std::string toml_string(std::string_view s) {
  std::string out = "\"";
  for (const char ch : s) {
    if (ch == '"' || ch == '\\') out += '\\';
    out += ch;
  }
  return out + "\"";
}

}  // namespace

std::span<const NumberKey> number_keys() { return kNumbers; }
std::span<const FlagKey> flag_keys() { return kFlags; }

RunConfig load_run_config(const std::string& path) { return from_root(ConfigNode::parse_file(path)); }

RunConfig parse_run_config(std::string_view text, const std::string& source_name) {
  return from_root(ConfigNode::parse_text(text, source_name));
}

std::string write_run_config_toml(const RunConfig& config, std::string_view comment) {
  RunConfig c = config;  // the accessors take a mutable config
  std::string out;
  if (!comment.empty()) out += fmt::format("# {}\n", comment);
  out += fmt::format("[robot]\nid = {}\nclock = {}\n", c.app.id,
                     toml_string(c.app.clock == ClockSync::Mode::estimate ? "estimate" : "shared"));
  if (!c.calibration_path.empty()) out += fmt::format("calibration = {}\n", toml_string(c.calibration_path));
  out += fmt::format("\n[bus]\nfrontend = {}\nbackend = {}\n", toml_string(c.frontend), toml_string(c.backend));
  if (!c.wheels_endpoint.empty()) out += fmt::format("wheels_endpoint = {}\n", toml_string(c.wheels_endpoint));
  out += fmt::format("\n[board]\ntype = {}\nbus = {}\n", toml_string(board_kind_name(c.board.kind)), c.board.bus);
  if (c.board.address) out += fmt::format("address = {}\n", *c.board.address);
  for (const auto table : kTables) {
    out += fmt::format("\n[{}]\n", table);
    for (const auto& k : kNumbers)
      if (k.table == table) out += fmt::format("{} = {}\n", k.key, number_text(k.field(c)));
    for (const auto& k : kFlags)
      if (k.table == table) out += fmt::format("{} = {}\n", k.key, k.field(c) ? "true" : "false");
    if (table == "safety" && c.app.robot.safety.arena) {
      const auto& a = *c.app.robot.safety.arena;
      out += fmt::format("{} = [{}, {}, {}, {}]\n", kArenaKey, number_text(a.min_m.x()), number_text(a.min_m.y()),
                         number_text(a.max_m.x()), number_text(a.max_m.y()));
    }
  }
  return out;
}

std::string config_reference_markdown() {
  RunConfig defaults;
  std::string out =
      "# Robot config keys\n\n"
      "<!-- Generated by `swarm-fw config-reference` from the key table in firmware/app/run_config.cpp; "
      "tests/fw checks that this file is current. Do not edit by hand. -->\n\n"
      "Every key of the `[control]`, `[leader]` and `[safety]` tables of a robot's config "
      "(firmware/app/robot.example.toml). A key that is not listed is refused, naming file, line and key; "
      "a missing key takes its default. `[robot]`, `[bus]` and `[board]` are described in docs/HARDWARE.md "
      "and docs/DEPLOY.md. `swarm-sim world` writes its robots' files with every key below.\n";
  for (const auto table : kTables) {
    out += fmt::format("\n## [{}]\n\n| key | unit | default | accepted | what |\n|---|---|---|---|---|\n", table);
    for (const auto& k : kNumbers)
      if (k.table == table)
        out += fmt::format("| `{}` | {} | {} | {} | {} |\n", k.key, k.unit.empty() ? "-" : k.unit,
                           number_text(k.field(defaults)), bounds_text(k), k.doc);
    for (const auto& k : kFlags)
      if (k.table == table)
        out +=
            fmt::format("| `{}` | - | {} | true, false | {} |\n", k.key, k.field(defaults) ? "true" : "false", k.doc);
    if (table == "safety")
      out += fmt::format("| `{}` | m | none | [x_min, y_min, x_max, y_max] | the arena the robots keep inside |\n",
                         kArenaKey);
  }
  return out;
}

}  // namespace jetswarm::fw
