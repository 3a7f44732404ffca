// swarm-bus-probe: one more subscriber on a running system's broker (scripts/bench-e2e). For --seconds it
// receives `poses` and `state/` and `wheels/` (what the robots and the world publish) and prints, per
// topic kind, messages per second received and the hop's latency p50/p99: arrival minus the payload's own
// stamp (`poses`: capture_time_s, which swarm-sim world with --latency 0 sets at publishing; `state/`:
// stamp_s; `wheels/`: stamp_s), all on this host's one monotonic clock. It also prints the broker's own
// inbound rates from `stats/broker`. One line per kind:
//   probe|<kind>|<msg/s>|<p50 ms>|<p99 ms>|<n>
//   broker_in|<kind: poses, state, wheels, other, all>|<msg/s into the broker>|<subscribers>|<publishers>
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <map>
#include <vector>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/bus/topics.hpp"
#include "jetswarm/command_line.hpp"
#include "jetswarm/time.hpp"

using namespace jetswarm;
using namespace std::chrono_literals;

namespace {

double percentile(std::vector<double>& v, double q) {
  if (v.empty()) return 0.0;
  const auto k = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

}  // namespace

int main(int argc, char** argv) {
  std::string backend = std::string(bus::kDefaultBackend);
  double seconds = 10.0;
  CLI::App app{"swarm-bus-probe: message rates and one-hop latency of poses, state/ and wheels/ on a running broker"};
  app.add_option("--backend", backend, "the broker's backend");
  app.add_option("--seconds", seconds, "how long to measure")->check(CLI::PositiveNumber);
  if (const auto done = parse_command_line(app, argc, argv)) return *done;

  zmq::context_t ctx(1);
  bus::SocketOptions options;
  options.receive_hwm = 100000;  // a probe that drops would measure its own queue
  bus::Subscriber sub(ctx, backend, options);
  for (std::string_view t :
       {bus::kPosesTopic, bus::kStatePrefix, std::string_view("wheels/"), std::string_view("stats/")})
    sub.subscribe(t);
  std::map<std::string, std::vector<double>> latency_ms;
  std::map<std::string, double> broker_in;  // kind -> msg/s into the broker (its newest stats)
  std::uint32_t subscribers = 0, publishers = 0;
  std::uint64_t stale_states = 0;
  const double start = monotonic_s();
  while (monotonic_s() - start < seconds) {
    auto r = sub.receive(100ms);
    if (!r) continue;
    const double now = monotonic_s();
    if (const auto* p = std::get_if<bus::Poses>(&r->message))
      latency_ms["poses"].push_back((now - p->capture_time_s) * 1e3);
    else if (const auto* s = std::get_if<bus::RobotState>(&r->message)) {
      latency_ms["state"].push_back((now - s->stamp_s) * 1e3);
      // The age of the pose each robot's control used, as it reports it (the stale stop's measure).
      latency_ms["pose_age"].push_back(s->pose_age_s * 1e3);
      if (s->mode == bus::Mode::stale) ++stale_states;
    } else if (const auto* w = std::get_if<bus::Wheels>(&r->message))
      latency_ms["wheels"].push_back((now - w->stamp_s) * 1e3);
    else if (const auto* b = std::get_if<bus::BrokerStats>(&r->message)) {
      broker_in.clear();
      for (const auto& t : b->topics) {
        const std::string_view topic = t.topic;
        const std::string kind = topic == bus::kPosesTopic              ? "poses"
                                 : topic.starts_with(bus::kStatePrefix) ? "state"
                                 : topic.starts_with("wheels/")         ? "wheels"
                                                                        : "other";
        broker_in[kind] += t.messages_per_s;
        broker_in["all"] += t.messages_per_s;
      }
      subscribers = b->subscribers;
      publishers = b->publishers;
    }
  }
  const double elapsed = monotonic_s() - start;
  for (auto& [kind, v] : latency_ms)
    std::printf("probe|%s|%.0f|%.3f|%.3f|%zu\n", kind.c_str(), static_cast<double>(v.size()) / elapsed,
                percentile(v, 0.5), percentile(v, 0.99), v.size());
  std::printf("stale|%llu\n", static_cast<unsigned long long>(stale_states));
  for (const auto& [kind, rate] : broker_in)
    std::printf("broker_in|%s|%.0f|%u|%u\n", kind.c_str(), rate, subscribers, publishers);
  return 0;
}
