// The C++ side of the Python interop test (test_interop.py):
//   bus_interop_peer publish-poses FRONTEND SECONDS   publish known poses every 20 ms
//   bus_interop_peer expect-goal BACKEND SEQ SECONDS  exit 0 once cmd/goal with SEQ arrives, 1 on timeout
//   bus_interop_peer publish-cameras FRONTEND SECONDS two cameras' frames (robot 1 in both) and obstacle
//                                                     lists every 20 ms, as two swarm-vision publish them
//   bus_interop_peer publish-camera-ahead FRONTEND SECONDS  cameras 0 and 1 (its clock 1 h ahead) see robot 1
//                                                     at x 1.50 for frames 1-50; then camera 1 hangs (no
//                                                     frames) and camera 0 sees it at x 1.00; every 20 ms
//   bus_interop_peer publish-external FRONTEND SECONDS  a cmd/external, a cmd/velocity and two 3.3 states (one with
//                                                     a command age, one without) every 20 ms, known values
//   bus_interop_peer expect-external BACKEND SEQ SECONDS  exit 0 once cmd/external with SEQ arrives, printing it
//   bus_interop_peer expect-velocity BACKEND ID SECONDS   exit 0 once a cmd/velocity arrives, printing it decoded
//                                                     whole and robot ID's entry as bus::find_velocity reads it
#include <iostream>
#include <string>
#include <thread>

#include "jetswarm/bus/client.hpp"

using namespace jetswarm::bus;
using namespace std::chrono_literals;

namespace {

std::chrono::steady_clock::time_point after_s(int seconds) {
  return std::chrono::steady_clock::now() + std::chrono::seconds(seconds);
}

// Known values for test_codec.py: every field of the 3.3 messages set away from its default.
int publish_external(zmq::context_t& ctx, const std::string& frontend, int seconds) {
  const auto until = after_s(seconds);
  Publisher pub(ctx, frontend);
  RobotState waiting;
  waiting.id = 4;
  waiting.stamp_s = 50.0;
  waiting.mode = Mode::external_waiting;
  waiting.echoed.external = 77;
  waiting.velocity_seq = 12;
  waiting.command_age_s = 0.375;
  waiting.group = "ext";
  RobotState fresh = waiting;
  fresh.id = 5;
  fresh.mode = Mode::external;
  fresh.velocity_seq = 0;
  fresh.command_age_s = std::nullopt;
  for (std::uint64_t seq = 1; std::chrono::steady_clock::now() < until; ++seq) {
    pub.publish(ExternalCmd{77, "ext", {3, 1}, 0.25, 0.125});
    pub.publish(VelocityCmd{
        0xABCDEF0123456789ull, seq, 100.25, VelocityKind::single_integrator, {{1, 0.5, -0.25}, {3, 0.125, 2.0}}});
    pub.publish(waiting);
    pub.publish(fresh);
    std::this_thread::sleep_for(20ms);
  }
  return 0;
}

int expect_external(zmq::context_t& ctx, const std::string& backend, std::uint64_t want, int seconds) {
  const auto until = after_s(seconds);
  Subscriber sub(ctx, backend);
  sub.subscribe(kExternalTopic);
  while (std::chrono::steady_clock::now() < until) {
    const auto r = sub.receive(50ms);
    if (!r) continue;
    const auto& x = std::get<ExternalCmd>(r->message);
    if (x.seq != want) continue;
    std::cout << "external " << x.seq << " '" << x.group << "' members";
    for (auto id : x.members) std::cout << " " << id;
    std::cout << " timeout " << x.command_timeout_s << " offset " << x.si_offset_m << std::endl;
    return 0;
  }
  std::cerr << "bus_interop_peer: no cmd/external with seq " << want << " (rejected: " << sub.rejections().total()
            << ")\n";
  return 1;
}

int expect_velocity(zmq::context_t& ctx, const std::string& backend, std::uint16_t id, int seconds) {
  const auto until = after_s(seconds);
  Subscriber sub(ctx, backend);
  sub.subscribe(kVelocityTopic);
  while (std::chrono::steady_clock::now() < until) {
    const auto raw = sub.receive_raw(50ms);
    if (!raw) continue;
    const Bytes payload{static_cast<const std::uint8_t*>(raw->payload.data()), raw->payload.size()};
    const auto whole = decode<VelocityCmd>(payload);
    const auto mine = find_velocity(payload, id);
    if (!whole || !mine) {
      std::cerr << "bus_interop_peer: cmd/velocity refused: " << (whole ? mine.error() : whole.error()).message()
                << "\n";
      return 1;
    }
    std::cout << "velocity source " << whole->source << " seq " << whole->seq << " stamp " << whole->stamp_s << " kind "
              << static_cast<int>(whole->kind) << " entries";
    for (const auto& e : whole->entries) std::cout << " " << e.id << ":" << e.a << ":" << e.b;
    std::cout << " | find " << id;
    if (mine->entry)
      std::cout << " " << mine->entry->a << ":" << mine->entry->b;
    else
      std::cout << " none";
    std::cout << std::endl;
    return 0;
  }
  std::cerr << "bus_interop_peer: no cmd/velocity (rejected: " << sub.rejections().total() << ")\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) {
    std::cerr << "usage: bus_interop_peer publish-poses|publish-cameras|publish-camera-ahead|publish-external FRONTEND "
                 "SECONDS "
                 "| expect-goal|expect-external BACKEND SEQ SECONDS | expect-velocity BACKEND ID SECONDS\n";
    return 2;
  }
  const std::string mode = argv[1];
  zmq::context_t ctx;
  if (mode == "publish-poses") {
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(std::stoi(argv[3]));
    Publisher pub(ctx, argv[2]);
    for (std::uint64_t seq = 1; std::chrono::steady_clock::now() < until; ++seq) {
      pub.publish(Poses{seq, 100.5, {{1, 0.5, 1.25, 0.3, 0.9, false}, {2, -2.0, 3.0, -3.0, 0.1, true}}});
      std::this_thread::sleep_for(20ms);
    }
    return 0;
  }
  if (mode == "publish-cameras") {
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(std::stoi(argv[3]));
    Publisher pub(ctx, argv[2]);
    for (std::uint64_t seq = 1; std::chrono::steady_clock::now() < until; ++seq) {
      // Robot 1 in the overlap: camera 0 at x 1.00 (quality 1), camera 1 at x 1.06 (quality 0.5); robot 3 only
      // in camera 1. Stamps 10 ms apart, as unsynchronised cameras.
      const double t = 200.0 + 0.02 * static_cast<double>(seq);
      pub.publish(Poses{seq, t, {{1, 1.00, 0.50, 0.0, 1.0, false}}, 0});
      pub.publish(Poses{seq, t + 0.01, {{1, 1.06, 0.50, 0.0, 0.5, false}, {3, 2.0, 0.8, 0.0, 0.9, false}}, 1});
      pub.publish(Obstacles{t, {{1.0, 1.0, 0.2}}, 0});
      pub.publish(Obstacles{t, {{1.05, 1.0, 0.2}, {3.0, 1.0, 0.1}}, 1});
      std::this_thread::sleep_for(20ms);
    }
    return 0;
  }
  if (mode == "publish-camera-ahead") {
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(std::stoi(argv[3]));
    Publisher pub(ctx, argv[2]);
    for (std::uint64_t seq = 1; std::chrono::steady_clock::now() < until; ++seq) {
      const double t = std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
      const bool hung = seq > 50;
      pub.publish(Poses{seq, t, {{1, hung ? 1.00 : 1.50, 0.50, 0.0, 1.0, false}}, 0});
      if (!hung) pub.publish(Poses{seq, t + 3600.0, {{1, 1.50, 0.50, 0.0, 1.0, false}}, 1});
      std::this_thread::sleep_for(20ms);
    }
    return 0;
  }
  if (mode == "publish-external") return publish_external(ctx, argv[2], std::stoi(argv[3]));
  if (mode == "expect-external" && argc >= 5)
    return expect_external(ctx, argv[2], std::stoull(argv[3]), std::stoi(argv[4]));
  if (mode == "expect-velocity" && argc >= 5)
    return expect_velocity(ctx, argv[2], static_cast<std::uint16_t>(std::stoi(argv[3])), std::stoi(argv[4]));
  if (mode == "expect-goal" && argc >= 5) {
    const std::uint64_t want = std::stoull(argv[3]);
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(std::stoi(argv[4]));
    Subscriber sub(ctx, argv[2]);
    sub.subscribe(kGoalTopic);
    while (std::chrono::steady_clock::now() < until) {
      const auto r = sub.receive(50ms);
      if (!r) continue;
      const auto& g = std::get<GoalCmd>(r->message);
      if (g.seq == want) {
        std::cout << "goal " << g.seq << " " << g.x_m << " " << g.y_m << " " << g.speed_mps << std::endl;
        return 0;
      }
    }
    std::cerr << "bus_interop_peer: no cmd/goal with seq " << want << " (rejected: " << sub.rejections().total()
              << ")\n";
    return 1;
  }
  std::cerr << "bus_interop_peer: unknown mode '" << mode << "'\n";
  return 2;
}
