// The C++ side of the Python interop test (test_interop.py):
//   bus_interop_peer publish-poses FRONTEND SECONDS   publish known poses every 20 ms
//   bus_interop_peer expect-goal BACKEND SEQ SECONDS  exit 0 once cmd/goal with SEQ arrives, 1 on timeout
//   bus_interop_peer publish-cameras FRONTEND SECONDS two cameras' frames (robot 1 in both) and obstacle
//                                                     lists every 20 ms, as two swarm-vision publish them
//   bus_interop_peer publish-camera-ahead FRONTEND SECONDS  cameras 0 and 1 (its clock 1 h ahead) see robot 1
//                                                     at x 1.50 for frames 1-50; then camera 1 hangs (no
//                                                     frames) and camera 0 sees it at x 1.00; every 20 ms
#include <iostream>
#include <string>
#include <thread>

#include "jetswarm/bus/client.hpp"

using namespace jetswarm::bus;
using namespace std::chrono_literals;

int main(int argc, char** argv) {
  if (argc < 4) {
    std::cerr
        << "usage: bus_interop_peer publish-poses|publish-cameras|publish-camera-ahead FRONTEND SECONDS | expect-goal "
           "BACKEND SEQ SECONDS\n";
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
