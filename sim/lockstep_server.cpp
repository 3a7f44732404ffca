// swarm-sim lockstep: the Lockstep simulator served to one client over a ZeroMQ REP socket (docs/PYTHON.md,
// "The lock-step simulator"; the Python API's jetswarm.simulate is its client). One request, one reply:
//   request ["step", DURATION_S, (TOPIC, PAYLOAD)*]: the messages the client publishes now (cmd/*), then
//            DURATION_S of simulated time;
//   reply   ["ok", TIME_S, (TOPIC, PAYLOAD)*]: the newest `poses` frame, each robot's newest state/<id>/ and the
//            world's truth on sim/truth, in the wire format (the same codec as the bus);
//   request ["close"]: reply ["ok", TIME_S] and exit 0. A malformed request gets ["error", WHY] and changes nothing.
#include <spdlog/spdlog.h>

#include <charconv>
#include <cstdio>
#include <zmq.hpp>
#include <zmq_addon.hpp>

#include "jetswarm/exit_code.hpp"
#include "jetswarm/sim/lockstep.hpp"
#include "jetswarm/sim/lockstep_server.hpp"
#include "jetswarm/stop_signal.hpp"

namespace jetswarm::sim {

namespace {

std::string text(const zmq::message_t& m) { return {static_cast<const char*>(m.data()), m.size()}; }

void send_all(zmq::socket_t& s, const std::vector<std::string>& head,
              const std::vector<std::pair<std::string, bus::Buffer>>& pairs) {
  const std::size_t frames = head.size() + 2 * pairs.size();
  std::size_t sent = 0;
  const auto flag = [&] { return ++sent < frames ? zmq::send_flags::sndmore : zmq::send_flags::none; };
  for (const auto& h : head) s.send(zmq::buffer(h), flag());
  for (const auto& [topic, payload] : pairs) {
    s.send(zmq::buffer(topic), flag());
    s.send(zmq::buffer(payload.data(), payload.size()), flag());
  }
}

std::optional<double> parse_duration(const std::string& s) {
  double d = 0.0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), d);
  if (ec != std::errc{} || end != s.data() + s.size() || !(d > 0.0) || d > 60.0) return std::nullopt;
  return d;
}

std::string time_text(double t) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6f", t);
  return buf;
}

// One "step" request's reply (or the reason it is refused).
Result<std::vector<std::pair<std::string, bus::Buffer>>, std::string> step(Lockstep& sim,
                                                                           std::vector<zmq::message_t>& req) {
  if (req.size() < 2 || req.size() % 2 != 0) return std::string("expected [step, DURATION_S, (TOPIC, PAYLOAD)*]");
  const auto duration = parse_duration(text(req[1]));
  if (!duration) return "duration '" + text(req[1]) + "' is not a number of seconds in (0, 60]";
  std::vector<bus::Message> in;
  for (std::size_t k = 2; k < req.size(); k += 2) {
    const std::string topic = text(req[k]);
    auto m = bus::decode_message(topic, {static_cast<const std::uint8_t*>(req[k + 1].data()), req[k + 1].size()});
    if (!m) return "message " + std::to_string(k / 2) + " on '" + topic + "' refused: " + m.error().message();
    in.push_back(std::move(m).value());
  }
  auto out = sim.advance(in, *duration);
  std::vector<std::pair<std::string, bus::Buffer>> pairs;
  if (out.poses) pairs.emplace_back(std::string(bus::kPosesTopic), bus::encode(*out.poses));
  for (const auto& s : out.states) pairs.emplace_back(bus::state_topic(s.id), bus::encode(s));
  pairs.emplace_back(std::string(kTruthTopic), bus::encode(out.truth));
  return pairs;
}

}  // namespace

int serve_lockstep(const Scenario& scenario, const std::string& bind, double idle_timeout_s) {
  Lockstep sim(scenario);
  zmq::context_t ctx(1);
  zmq::socket_t rep(ctx, zmq::socket_type::rep);
  rep.set(zmq::sockopt::linger, 0);
  rep.bind(bind);
  std::printf("endpoint %s\n", rep.get(zmq::sockopt::last_endpoint).c_str());
  std::fflush(stdout);
  spdlog::info("lockstep: {} robots, serving on {}", sim.robots(), rep.get(zmq::sockopt::last_endpoint));
  double idle_s = 0.0;
  while (!stop_requested()) {
    zmq::pollitem_t item{rep.handle(), 0, ZMQ_POLLIN, 0};
    if (zmq::poll(&item, 1, std::chrono::milliseconds(200)) == 0) {
      idle_s += 0.2;
      if (idle_s > idle_timeout_s) {
        spdlog::warn("lockstep: no request for {:.0f} s: exiting (--idle-timeout)", idle_timeout_s);
        return kExitFailed;
      }
      continue;
    }
    idle_s = 0.0;
    std::vector<zmq::message_t> req;
    (void)zmq::recv_multipart(rep, std::back_inserter(req));
    const std::string verb = req.empty() ? "" : text(req[0]);
    if (verb == "close") {
      send_all(rep, {"ok", time_text(sim.time_s())}, {});
      return kExitOk;
    }
    if (verb != "step") {
      send_all(rep, {"error", "unknown request '" + verb + "' (step or close)"}, {});
      continue;
    }
    auto reply = step(sim, req);
    if (!reply)
      send_all(rep, {"error", reply.error()}, {});
    else
      send_all(rep, {"ok", time_text(sim.time_s())}, reply.value());
  }
  return kExitOk;
}

}  // namespace jetswarm::sim
