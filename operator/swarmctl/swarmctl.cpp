// swarmctl: the operator's command line. Sets the formation, goal, path, parameters and e-stop, and
// waits until every robot's state echoes the command's sequence number (repeating the command: a
// robot may miss one copy); `watch` prints the swarm live. Every command is checked with the
// dashboard's rules (jetswarm::checks) before anything is sent: a refusal exits 2, as bad input does.
#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <map>
#include <set>
#include <span>
#include <thread>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/checks/cli.hpp"
#include "jetswarm/checks/commands.hpp"
#include "jetswarm/command_line.hpp"
#include "jetswarm/config.hpp"
#include "jetswarm/log.hpp"
#include "jetswarm/sim/scenario.hpp"
#include "jetswarm/stop_signal.hpp"
#include "jetswarm/time.hpp"

using namespace std::chrono_literals;
using namespace jetswarm;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

namespace {

struct Options {
  std::string frontend = std::string(bus::kDefaultFrontend);
  std::string backend = std::string(bus::kDefaultBackend);
  std::vector<int> robots;  // to confirm; empty: every robot heard during discovery
  double timeout_s = 5.0;
};

// A unique, increasing sequence number across invocations: milliseconds of wall-clock time.
std::uint64_t next_seq() {
  return static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count());
}

std::uint64_t echoed(const bus::RobotState& s, std::string_view topic) {
  if (topic == bus::kFormationTopic) return s.echoed.formation;
  if (topic == bus::kGoalTopic) return s.echoed.goal;
  if (topic == bus::kPathTopic) return s.echoed.path;
  if (topic == bus::kParamsTopic) return s.echoed.params;
  return s.echoed.estop;
}

// The command socket: an XPUB connected to the broker's frontend (which subscribes to everything).
// Unlike a PUB it tells when that subscription has arrived, i.e. from when a copy is delivered rather
// than dropped: the first copy goes out at that moment, with no fixed settling wait.
class CommandLink {
 public:
  CommandLink(zmq::context_t& ctx, const std::string& endpoint) : socket_(ctx, zmq::socket_type::xpub) {
    bus::apply_options(socket_, bus::SocketOptions{});
    socket_.connect(endpoint);
  }
  /// True once the broker's subscription arrived (reads what it sent without blocking).
  bool ready() {
    zmq::message_t m;
    while (socket_.recv(m, zmq::recv_flags::dontwait))
      if (m.size() >= 1 && static_cast<const char*>(m.data())[0] == 1) ready_ = true;
    return ready_;
  }
  void publish(const bus::Message& cmd) {
    const std::string topic = bus::topic_of(cmd);
    const bus::Buffer payload = bus::encode(cmd);
    if (socket_.send(zmq::buffer(topic), zmq::send_flags::sndmore | zmq::send_flags::dontwait))
      socket_.send(zmq::buffer(payload.data(), payload.size()), zmq::send_flags::dontwait);
  }
  zmq::socket_t& socket() { return socket_; }

 private:
  zmq::socket_t socket_;
  bool ready_ = false;
};

constexpr int kBadInput = 2;  // docs/DASHBOARD.md (swarmctl): 2 for bad input, 1 for not confirmed

// Checks a command against the robots that will receive it (the formation: a preset applies to
// these robots, and every id in it must be one of them).
using RobotCheck = std::function<checks::Refused(std::span<const int>)>;

int refuse(std::string_view what, const checks::Refusal& r) {
  std::fprintf(stderr, "swarmctl %.*s: refused: %s\n", static_cast<int>(what.size()), what.data(), r.message.c_str());
  return kBadInput;
}

// Publishes `cmd` until every robot echoes its seq, or the timeout. Exit status 0 when all confirmed.
// The first copy goes out the moment the broker's link is up (the e-stop above all), unless
// `check_robots` must first see which robots there are (the formation).
int deliver(const Options& o, const bus::Message& cmd, std::uint64_t seq, const RobotCheck& check_robots = {}) {
  zmq::context_t ctx(1);
  CommandLink link(ctx, o.frontend);  // first: its connection is the one the first copy waits for
  bus::Subscriber sub(ctx, o.backend);
  sub.subscribe(bus::kStatePrefix);
  const std::string topic = bus::topic_of(cmd);
  const bool estop = std::holds_alternative<bus::EstopCmd>(cmd);

  std::set<int> expected(o.robots.begin(), o.robots.end());
  std::map<int, bus::RobotState> last;
  const double start = monotonic_s();
  // Discovery: without --robots, confirm with every robot heard in the first second.
  const double discover_until = start + (expected.empty() ? 1.0 : 0.0);
  bool checked = !check_robots;
  std::optional<double> next_publish;  // none sent yet
  std::set<int> confirmed;
  while (!stop_requested() && monotonic_s() - start < o.timeout_s) {
    if (!checked && monotonic_s() >= discover_until) {
      const std::vector<int> ids(expected.begin(), expected.end());
      if (ids.empty()) break;  // no robot to check against: reported below, nothing sent
      if (auto r = check_robots(ids)) return refuse(topic, *r);
      checked = true;
    }
    if (checked && link.ready() && (!next_publish || monotonic_s() >= *next_publish)) {
      link.publish(cmd);
      // Repeats until confirmed: the e-stop often, so that a robot that missed a copy stops soon.
      next_publish = monotonic_s() + (estop ? 0.1 : 0.5);
    }
    zmq::pollitem_t items[] = {{sub.socket().handle(), 0, ZMQ_POLLIN, 0}, {link.socket().handle(), 0, ZMQ_POLLIN, 0}};
    zmq::poll(items, 2, next_publish ? 20ms : 2ms);
    while (auto r = sub.receive(0ms)) {
      if (const auto* s = std::get_if<bus::RobotState>(&r->message)) {
        last[s->id] = *s;
        if (monotonic_s() < discover_until && o.robots.empty()) expected.insert(s->id);
        if (echoed(*s, topic) == seq) confirmed.insert(s->id);
      }
    }
    if (next_publish && monotonic_s() >= discover_until && !expected.empty()) {
      bool all = true;
      for (int id : expected) all = all && confirmed.count(id) != 0U;
      if (all) break;
    }
  }
  if (expected.empty()) {
    std::fprintf(stderr, "swarmctl: no robot answered on %s within %.1f s (is the broker running? robots?)\n",
                 o.backend.c_str(), o.timeout_s);
    return 1;
  }
  if (!checked) {
    std::fprintf(stderr, "swarmctl: %s not sent: stopped before the robots were discovered\n", topic.c_str());
    return 1;
  }
  std::string missing;
  for (int id : expected) {
    if (confirmed.count(id) != 0U) continue;
    missing += " " + std::to_string(id);
    const auto it = last.find(id);
    if (it != last.end() && !it->second.last_error.empty())
      missing += " (" + it->second.last_error + ")";
    else if (it == last.end())
      missing += " (no state heard)";
  }
  if (!missing.empty()) {
    std::fprintf(stderr, "swarmctl: %s seq %llu not confirmed by robot(s):%s\n", topic.c_str(),
                 static_cast<unsigned long long>(seq), missing.c_str());
    return 1;
  }
  std::string who;
  for (int id : expected) who += " " + std::to_string(id);
  std::printf("%s seq %llu confirmed by robot(s):%s\n", topic.c_str(), static_cast<unsigned long long>(seq),
              who.c_str());
  return 0;
}

bus::FormationCmd formation_from_scenario(const sim::Scenario& sc) {
  bus::FormationCmd cmd;
  const auto& g = sc.groups.at(0);
  cmd.leader_id = static_cast<std::uint16_t>(g.leader_id);
  if (!g.formation || g.formation->followers.empty()) {
    cmd.preset = "column";  // the leader alone
    cmd.spacing_m = 0.3;
    return cmd;
  }
  for (const auto& f : g.formation->followers) {
    bus::FollowerSpec s;
    s.id = static_cast<std::uint16_t>(f.id);
    if (const auto* lp = std::get_if<control::LPsiSpec>(&f.law)) {
      s.law = bus::FormationLaw::l_psi;
      s.leaders = {static_cast<std::uint16_t>(lp->leader)};
      s.l_m = {lp->l_m};
      s.psi_rad = lp->psi_rad;
      s.frame = lp->frame == control::BearingFrame::World ? bus::BearingFrame::world : bus::BearingFrame::leader;
    } else {
      const auto& ll = std::get<control::LLSpec>(f.law);
      s.law = bus::FormationLaw::l_l;
      s.leaders = {static_cast<std::uint16_t>(ll.leader_i), static_cast<std::uint16_t>(ll.leader_j)};
      s.l_m = {ll.l_ik_m, ll.l_jk_m};
      s.side = static_cast<std::int8_t>(ll.side);
    }
    cmd.followers.push_back(s);
  }
  return cmd;
}

int watch(const Options& o, std::optional<double> duration_s) {
  zmq::context_t ctx(1);
  bus::Subscriber sub(ctx, o.backend);
  sub.subscribe(bus::kStatePrefix);
  sub.subscribe(bus::kPosesTopic);
  std::map<int, std::pair<bus::RobotState, double>> states;  // state, arrival
  std::map<int, std::pair<bus::RobotPose, double>> poses;
  const double start = monotonic_s();
  double next_print = start;
  while (!stop_requested() && (!duration_s || monotonic_s() - start < *duration_s)) {
    if (auto r = sub.receive(50ms)) {
      if (const auto* s = std::get_if<bus::RobotState>(&r->message)) states[s->id] = {*s, monotonic_s()};
      if (const auto* p = std::get_if<bus::Poses>(&r->message))
        for (const auto& rp : p->robots) poses[rp.id] = {rp, monotonic_s()};
    }
    if (monotonic_s() < next_print) continue;
    next_print = monotonic_s() + 0.5;
    std::printf("---- %.1f s\n%-4s %8s %8s %8s  %-18s %9s %9s  %s\n", monotonic_s() - start, "id", "x_m", "y_m",
                "hdg_deg", "mode", "pose_age", "state_age", "link");
    std::set<int> ids;
    for (const auto& [id, s] : states) ids.insert(id);
    for (const auto& [id, p] : poses) ids.insert(id);
    for (int id : ids) {
      const auto st = states.find(id);
      const auto ps = poses.find(id);
      const double state_age = st == states.end() ? 1e9 : monotonic_s() - st->second.second;
      const bool lost = state_age > 1.0;
      std::printf("%-4d %8.3f %8.3f %8.1f  %-18s %9.3f %9.3f  %s\n", id,
                  ps != poses.end() ? ps->second.first.x_m : kNaN, ps != poses.end() ? ps->second.first.y_m : kNaN,
                  ps != poses.end() ? ps->second.first.heading_rad * 180.0 / kPi : kNaN,
                  st != states.end() ? std::string(bus::to_string(st->second.first.mode)).c_str() : "-",
                  st != states.end() ? st->second.first.pose_age_s : kNaN, state_age > 1e8 ? kNaN : state_age,
                  lost ? "LOST" : "ok");
    }
    std::fflush(stdout);
  }
  return 0;
}

int wait_for(const Options& o, int robot, const std::string& mode) {
  zmq::context_t ctx(1);
  bus::Subscriber sub(ctx, o.backend);
  sub.subscribe(bus::state_topic(static_cast<std::uint16_t>(robot)));
  const double start = monotonic_s();
  double next_report = start + 5.0;
  std::string last_mode = "(no state yet)";
  while (!stop_requested() && monotonic_s() - start < o.timeout_s) {
    if (auto r = sub.receive(100ms)) {
      if (const auto* s = std::get_if<bus::RobotState>(&r->message)) {
        last_mode = std::string(bus::to_string(s->mode));
        if (last_mode == mode) {
          std::printf("robot %d is %s after %.1f s\n", robot, mode.c_str(), monotonic_s() - start);
          return 0;
        }
      }
    }
    if (monotonic_s() >= next_report) {
      std::printf("waiting for robot %d to be %s: %s, %.0f s\n", robot, mode.c_str(), last_mode.c_str(),
                  monotonic_s() - start);
      std::fflush(stdout);
      next_report = monotonic_s() + 5.0;
    }
  }
  std::fprintf(stderr, "swarmctl: robot %d not %s within %.0f s (last mode: %s)\n", robot, mode.c_str(), o.timeout_s,
               last_mode.c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "swarmctl: the operator's commands to the swarm, through swarm-broker. Each command is repeated until\n"
      "every robot's state confirms it (or --timeout), and swarmctl says which robots did not.\n"
      "Examples:\n"
      "  swarmctl formation triangle --leader 1 --spacing 0.3\n"
      "  swarmctl goal 5.8 8.0 --speed 0.12\n"
      "  swarmctl resume            (robots start e-stopped)\n"
      "  swarmctl estop\n"
      "  swarmctl watch"};
  app.require_subcommand(1);
  Options o;
  std::string robots;
  std::string log_level = "warn";
  app.add_option("--frontend", o.frontend, "the broker's frontend (commands are published there)");
  app.add_option("--backend", o.backend, "the broker's backend (robot states are read there)");
  app.add_option("--robots", o.robots, "robot ids that must confirm (default: every robot heard within 1 s)")
      ->delimiter(',');
  app.add_option("--timeout", o.timeout_s, "seconds to wait for confirmation")
      ->check(checks::finite_in(0.0, 3600.0, true));
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error or off");
  checks::Limits limits;  // the dashboard's defaults
  app.add_option("--offset-d", limits.offset_d_m, "the robots' offset point d, m (checks a preset formation)")
      ->check(checks::finite_in(0.0, 1.0, true));

  auto* formation = app.add_subcommand("formation", "set the formation: a preset, or the one of a scenario file");
  std::string preset;
  int leader = 1;
  double spacing = 0.3;
  std::string formation_scenario;
  formation->add_option("preset", preset, "triangle, horizontal_line, vertical_line, abreast, column or wedge");
  formation->add_option("--leader", leader, "the leader's robot id");
  formation->add_option("--spacing", spacing, "metres between neighbours")->check(checks::finite_in(0.0, 1e9, true));
  formation->add_option("--scenario", formation_scenario, "take leader and followers from this scenario file");

  auto* goal = app.add_subcommand("goal", "send the leader to a goal (x y in metres, floor frame)");
  std::vector<double> xy;
  double speed = 0.12;
  std::string goal_scenario;
  goal->add_option("xy", xy, "x y")->expected(2)->check(checks::finite_in(-1e9, 1e9));
  goal->add_option("--speed", speed, "nominal speed, m/s")->check(checks::finite_in(0.0, 1e9, true));
  goal->add_option("--scenario", goal_scenario, "take the goal and speed from this scenario file");

  auto* path = app.add_subcommand("path", "send the leader along waypoints: x1,y1 x2,y2 ...");
  std::vector<std::string> points;
  path->add_option("points", points, "waypoints as x,y")->required();
  path->add_option("--speed", speed, "speed along the path, m/s")->check(checks::finite_in(0.0, 1e9, true));

  auto* params = app.add_subcommand("params", "set control parameters: key=value ... (e.g. k_l_per_s=1.5)");
  std::vector<std::string> kv;
  params->add_option("pairs", kv, "key=value pairs")->required();

  auto* estop = app.add_subcommand("estop", "stop every robot now (latched until resume)");
  auto* resume = app.add_subcommand("resume", "release the e-stop");
  auto* watch_cmd = app.add_subcommand("watch", "print every robot's pose, mode and staleness live");
  std::optional<double> duration;
  watch_cmd->add_option("--duration", duration, "stop after this many seconds")
      ->check(checks::finite_in(0.0, 1e9, true));
  auto* wait = app.add_subcommand("wait", "wait until a robot reports a mode (e.g. goal_reached)");
  int wait_robot = 1;
  std::string wait_mode = "goal_reached";
  wait->add_option("--robot", wait_robot, "robot id");
  wait->add_option("--mode", wait_mode, "the mode to wait for");

  if (const auto done = jetswarm::parse_command_line(app, argc, argv)) return *done;
  if (!setup_logging("swarmctl", log_level)) {
    std::fprintf(stderr, "swarmctl: unknown --log-level '%s'\n", log_level.c_str());
    return kBadInput;
  }
  install_stop_signal_handlers();

  try {
    const std::uint64_t seq = next_seq();
    if (*formation) {
      bus::FormationCmd cmd;
      if (!formation_scenario.empty()) {
        cmd = formation_from_scenario(sim::load_scenario(formation_scenario));
      } else if (!preset.empty()) {
        cmd.leader_id = static_cast<std::uint16_t>(leader);
        cmd.preset = preset;
        cmd.spacing_m = spacing;
      } else {
        std::fprintf(stderr, "swarmctl formation: give a preset or --scenario FILE\n");
        return kBadInput;
      }
      cmd.seq = seq;
      return deliver(o, cmd, seq,
                     [&](std::span<const int> heard) { return checks::check_formation(cmd, heard, limits); });
    }
    if (*goal) {
      bus::GoalCmd cmd{seq, 0.0, 0.0, speed};
      if (!goal_scenario.empty()) {
        const auto sc = sim::load_scenario(goal_scenario);
        const auto* g = std::get_if<control::GoalTask>(&sc.groups.at(0).task);
        if (g == nullptr) {
          std::fprintf(stderr, "swarmctl goal: %s has no goal task\n", goal_scenario.c_str());
          return kBadInput;
        }
        cmd.x_m = g->goal.x();
        cmd.y_m = g->goal.y();
        cmd.speed_mps = g->speed_mps;
      } else if (xy.size() == 2) {
        cmd.x_m = xy[0];
        cmd.y_m = xy[1];
      } else {
        std::fprintf(stderr, "swarmctl goal: give x y or --scenario FILE\n");
        return kBadInput;
      }
      if (auto r = checks::check_goal(cmd, limits)) return refuse("goal", *r);
      return deliver(o, cmd, seq);
    }
    if (*path) {
      bus::PathCmd cmd;
      cmd.seq = seq;
      cmd.speed_mps = speed;
      for (const auto& p : points) {
        double x = 0.0;
        double y = 0.0;
        if (std::sscanf(p.c_str(), "%lf,%lf", &x, &y) != 2 || !std::isfinite(x) || !std::isfinite(y)) {
          std::fprintf(stderr, "swarmctl path: '%s' is not x,y\n", p.c_str());
          return kBadInput;
        }
        cmd.waypoints.push_back({x, y});
      }
      if (auto r = checks::check_path(cmd, limits)) return refuse("path", *r);
      return deliver(o, cmd, seq);
    }
    if (*params) {
      bus::ParamsCmd cmd;
      cmd.seq = seq;
      for (const auto& p : kv) {
        const auto eq = p.find('=');
        char* end = nullptr;
        const double v = eq == std::string::npos ? kNaN : std::strtod(p.c_str() + eq + 1, &end);
        if (eq == std::string::npos || end == nullptr || *end != '\0' || !std::isfinite(v)) {
          std::fprintf(stderr, "swarmctl params: '%s' is not key=number\n", p.c_str());
          return kBadInput;
        }
        cmd.params.push_back({p.substr(0, eq), v});
      }
      if (auto r = checks::check_params(cmd)) return refuse("params", *r);
      return deliver(o, cmd, seq);
    }
    if (*estop || *resume) return deliver(o, bus::EstopCmd{seq, static_cast<bool>(*estop)}, seq);
    if (*watch_cmd) return watch(o, duration);
    if (*wait) return wait_for(o, wait_robot, wait_mode);
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "swarmctl: %s\n", e.what());
    return kBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "swarmctl: %s\n", e.what());
    return 1;
  }
  return kBadInput;
}
