// swarmctl's delivery: jetswarm::command_delivery's tracker (what the dashboard uses too) over an XPUB
// to the broker's frontend and a subscription to the robots' states on its backend.
#include <chrono>
#include <cstdio>
#include <set>

#include "command_link.hpp"
#include "jetswarm/delivery/engages_seen.hpp"
#include "jetswarm/delivery/tracker.hpp"
#include "jetswarm/exit_code.hpp"
#include "jetswarm/stop_signal.hpp"
#include "jetswarm/swarmctl/commands.hpp"
#include "jetswarm/time.hpp"

using namespace std::chrono_literals;

namespace jetswarm::swarmctl {

namespace {

constexpr double kDiscoverS = 1.0;  // without --robots: every robot heard this long is expected

// The ids of the robots whose state arrives until `until_s` (or `end_s`, or a stop signal), and the engages
// in force that their states and the brokers' e-stop words show.
std::vector<int> discover(bus::Subscriber& sub, double until_s, double end_s, delivery::EngagesSeen& seen) {
  std::set<int> ids;
  while (!stop_requested() && monotonic_s() < until_s && monotonic_s() < end_s) {
    auto r = sub.receive(20ms);
    if (!r) continue;
    if (const auto* s = std::get_if<bus::RobotState>(&r->message)) {
      ids.insert(s->id);
      seen.on_state(*s);
    } else if (const auto* e = std::get_if<bus::EstopCmd>(&r->message)) {
      seen.on_estop(*e);
    }
  }
  return {ids.begin(), ids.end()};
}

bool is_resume(const bus::Message& m) {
  const auto* e = std::get_if<bus::EstopCmd>(&m);
  return e && !e->engaged();
}

std::string ids_text(const std::vector<int>& ids) {
  std::string out;
  for (int id : ids) out += " " + std::to_string(id);
  return out;
}

// Nothing at all heard on the backend: most likely the wrong address, so the message leads with it.
int no_robot(const Options& o, double waited_s) {
  std::fprintf(stderr,
               "swarmctl: no robot state heard from %s within %.1f s: is the broker address right (--backend)? "
               "is swarm-broker running there, and are the robots on it?\n",
               o.backend.c_str(), waited_s);
  return kExitFailed;
}

int outcome(const Options& o, const delivery::CommandReport& r, const std::optional<std::string>& group,
            bool any_state_heard) {
  if (r.expected.empty() && !any_state_heard) return no_robot(o, o.timeout_s);
  if (r.expected.empty() && group && r.topic != bus::kFormationTopic) {
    const std::string which = group->empty() ? "the default group" : "group '" + *group + "'";
    std::fprintf(stderr,
                 "swarmctl: no robot answered in %s on %s within %.1f s: robots are heard, none of them in it (a "
                 "robot joins a group when a formation names it: swarmctl formation ... --group NAME)\n",
                 which.c_str(), o.backend.c_str(), o.timeout_s);
    return kExitFailed;
  }
  if (r.expected.empty()) return no_robot(o, o.timeout_s);
  std::string missing;
  for (int id : r.expected) {
    if (r.confirmed.count(id) != 0U) continue;
    missing += " " + std::to_string(id);
    if (const auto it = r.last_error.find(id); it != r.last_error.end())
      missing += " (" + it->second + ")";
    else if (r.heard.count(id) == 0U)
      missing += " (no state heard)";
  }
  const auto seq = static_cast<unsigned long long>(r.seq);
  if (!missing.empty()) {
    std::fprintf(stderr, "swarmctl: %s seq %llu not confirmed by robot(s):%s\n", r.topic.c_str(), seq, missing.c_str());
    return kExitFailed;
  }
  std::printf("%s seq %llu confirmed by robot(s):%s\n", r.topic.c_str(), seq, ids_text(r.expected).c_str());
  return kExitOk;
}

}  // namespace

int deliver(const Options& o, bus::Message command, const RobotCheck& check_robots) {
  zmq::context_t ctx(1);
  CommandLink link(ctx, o.frontend);  // first: its connection is the one the first copy waits for
  bus::Subscriber sub(ctx, o.backend);
  sub.subscribe(bus::kStatePrefix);
  sub.subscribe(bus::kEstopTopic);
  const double start_s = monotonic_s();
  const double end_s = start_s + o.timeout_s;

  std::vector<int> expected = o.robots;
  std::optional<double> discover_until_s;
  if (expected.empty()) discover_until_s = start_s + kDiscoverS;
  // A resume names the engages seen in force (docs/PROTOCOL.md 4b): it is made after listening, as a checked
  // command is; with --robots too, so that their states (each robot's own start engage) are heard.
  const bool resume = is_resume(command);
  if (resume) {
    delivery::EngagesSeen seen;
    const auto heard = discover(sub, start_s + kDiscoverS, end_s, seen);
    if (expected.empty()) expected = heard;
    if (expected.empty()) return no_robot(o, monotonic_s() - start_s);
    discover_until_s.reset();
    command = seen.resume();
    std::printf("resume names %zu engage(s) in force, from %zu robot(s) and the brokers\n",
                std::get<bus::EstopCmd>(command).releases.size(), seen.robots_heard());
  }
  if (check_robots) {  // nothing goes out before the robots it is checked against are known
    if (discover_until_s) {
      delivery::EngagesSeen unused;
      expected = discover(sub, *discover_until_s, end_s, unused);
      if (expected.empty()) return no_robot(o, monotonic_s() - start_s);
      if (monotonic_s() < *discover_until_s) {
        std::fprintf(stderr, "swarmctl: %s not sent: stopped before the robots were discovered\n",
                     bus::topic_of(command).c_str());
        return kExitFailed;
      }
      discover_until_s.reset();
    }
    if (auto r = check_robots(expected)) {
      std::fprintf(stderr, "swarmctl %s: refused: %s\n", bus::topic_of(command).c_str(), r->message.c_str());
      return kExitBadInput;
    }
  }

  delivery::CommandOptions options;
  options.repeat_every_s = 0.5;
  options.estop_repeat_every_s = 0.1;  // a robot that missed a copy stops soon
  options.timeout_s = o.timeout_s;
  delivery::CommandTracker tracker(options);
  const bus::Message command_copy = command;
  const std::uint64_t seq = tracker.submit(std::move(command), expected, start_s, discover_until_s).seq;
  bool sent = false;
  bool any_state_heard = false;  // from any robot, addressed or not: tells a wrong address from an empty group
  while (!stop_requested() && monotonic_s() < end_s && tracker.status(seq) == delivery::CommandStatus::pending) {
    if (link.ready()) {
      for (const auto& m : tracker.due(monotonic_s())) link.publish(m);
      sent = true;
    }
    zmq::pollitem_t items[] = {{sub.socket().handle(), 0, ZMQ_POLLIN, 0}, {link.socket().handle(), 0, ZMQ_POLLIN, 0}};
    zmq::poll(items, 2, sent ? 20ms : 2ms);
    while (auto r = sub.receive(0ms))
      if (const auto* s = std::get_if<bus::RobotState>(&r->message)) {
        any_state_heard = true;
        tracker.on_state(*s);
      }
  }
  return outcome(o, *tracker.report(seq), delivery::group_of(command_copy), any_state_heard);
}

}  // namespace jetswarm::swarmctl
