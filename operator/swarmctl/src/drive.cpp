// swarmctl drive: a quick manual test of the external task (docs/PROTOCOL.md 4c): puts one robot under it, then
// streams its (v, w) as cmd/velocity steps for a while, then zero steps: the robot stops, and stays in the task.
#include <chrono>
#include <cstdio>
#include <thread>

#include "command_link.hpp"
#include "jetswarm/bus/estop_latch.hpp"
#include "jetswarm/exit_code.hpp"
#include "jetswarm/stop_signal.hpp"
#include "jetswarm/swarmctl/commands.hpp"
#include "jetswarm/time.hpp"

namespace jetswarm::swarmctl {

namespace {

int bad_input(const std::string& problem) {
  std::fprintf(stderr, "swarmctl drive: %s\n", problem.c_str());
  return kExitBadInput;
}

// Streams `v`, `w` for `duration_s` at `rate_hz`, then zero for 0.2 s; false when the broker's link never came up.
bool stream(const Options& o, const DriveArgs& a) {
  zmq::context_t ctx(1);
  CommandLink link(ctx, o.frontend);
  const double start = monotonic_s();
  while (!link.ready()) {
    if (stop_requested() || monotonic_s() - start > o.timeout_s) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  bus::VelocityCmd step{bus::random_id(), 0, 0.0, bus::VelocityKind::unicycle, {}};
  const auto id = static_cast<std::uint16_t>(a.robot);
  const double period = 1.0 / a.rate_hz;
  const double begin = monotonic_s();
  for (double next = begin; !stop_requested(); next += period) {
    const double now = monotonic_s();
    const bool driving = now - begin < a.duration_s;
    if (!driving && now - begin > a.duration_s + 0.2) break;
    step.seq += 1;
    step.stamp_s = now;
    step.entries = {{id, driving ? a.v_mps : 0.0, driving ? a.w_radps : 0.0}};
    link.publish(step);
    std::this_thread::sleep_for(std::chrono::duration<double>(std::max(0.0, next + period - monotonic_s())));
  }
  std::printf("drive: %llu steps sent to robot %d (%.3f m/s, %.3f rad/s for %.1f s, then 0)\n",
              static_cast<unsigned long long>(step.seq), a.robot, a.v_mps, a.w_radps, a.duration_s);
  return true;
}

}  // namespace

int send_drive(const Options& o, const DriveArgs& a) {
  if (auto why = bus::refuse_group_name(a.group)) return bad_input("--group: " + *why);
  if (a.robot < 0 || a.robot > 65535) return bad_input("robot id " + std::to_string(a.robot) + " not in [0, 65535]");
  Options to = o;
  to.robots = {a.robot};
  bus::ExternalCmd cmd;
  cmd.group = a.group;
  cmd.members = {static_cast<std::uint16_t>(a.robot)};
  if (const int rc = deliver(to, cmd); rc != kExitOk) return rc;
  if (!stream(o, a)) {
    std::fprintf(stderr, "swarmctl drive: no link to the broker at %s within %.1f s\n", o.frontend.c_str(),
                 o.timeout_s);
    return kExitFailed;
  }
  return kExitOk;
}

}  // namespace jetswarm::swarmctl
