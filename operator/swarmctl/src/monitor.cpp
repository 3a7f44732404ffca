// swarmctl watch and wait: the robots' states (and the cameras' poses, fused as every reader fuses them) read,
// nothing sent.
#include <chrono>
#include <cstdio>
#include <limits>
#include <map>
#include <set>

#include "jetswarm/bus/clock_sync.hpp"
#include "jetswarm/bus/fusion.hpp"
#include "jetswarm/exit_code.hpp"
#include "jetswarm/geometry.hpp"
#include "jetswarm/stop_signal.hpp"
#include "jetswarm/swarmctl/commands.hpp"
#include "jetswarm/time.hpp"

using namespace std::chrono_literals;

namespace jetswarm::swarmctl {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The frame on this PC's clock for fusion (the robots' per-camera offset: bus/clock_sync.hpp), nullopt for an
// outlier the robots refuse too: a camera 1 h ahead would otherwise hold every other camera out of the window.
std::optional<bus::Poses> on_local_clock(bus::CameraClocks& clocks, const bus::Poses& p) {
  const auto local = clocks.to_local(p.camera_id, p.capture_time_s, monotonic_s());
  if (!local) return std::nullopt;
  bus::Poses frame = p;
  frame.capture_time_s = *local;
  return frame;
}

// One line per camera heard: its clock offset and the sightings fusion refused (a camera that disagrees).
void print_cameras(const bus::CameraClocks& clocks, const bus::PoseFusion& fusion) {
  for (const auto& [cam, clock] : clocks.clocks()) {
    const auto refused = fusion.disagreements().find(cam);
    std::printf("camera %u: clock offset %+.3f s, %llu frames refused (clock), %llu sightings refused (disagree)\n",
                static_cast<unsigned>(cam), clock.offset_s().value_or(kNaN),
                static_cast<unsigned long long>(clock.outliers()),
                static_cast<unsigned long long>(refused == fusion.disagreements().end() ? 0 : refused->second));
  }
}

}  // namespace

int watch(const Options& o, std::optional<double> duration_s) {
  zmq::context_t ctx(1);
  bus::Subscriber sub(ctx, o.backend);
  sub.subscribe(bus::kStatePrefix);
  sub.subscribe(bus::kPosesTopic);
  std::map<int, std::pair<bus::RobotState, double>> states;  // state, arrival
  // One pose per robot however many cameras see it: the robots' and the dashboard's rule (bus/fusion.hpp).
  bus::FrameFusion fusion;
  bus::CameraClocks clocks;
  std::map<int, std::pair<bus::FusedPose, double>> poses;  // fused pose, arrival
  const double start = monotonic_s();
  double next_print = start;
  while (!stop_requested() && (!duration_s || monotonic_s() - start < *duration_s)) {
    if (auto r = sub.receive(50ms)) {
      if (const auto* s = std::get_if<bus::RobotState>(&r->message)) states[s->id] = {*s, monotonic_s()};
      if (const auto* p = std::get_if<bus::Poses>(&r->message))
        if (const auto frame = on_local_clock(clocks, *p))
          for (const auto& f : fusion.take(*frame)) poses[f.pose.id] = {f, monotonic_s()};
    }
    if (monotonic_s() < next_print) continue;
    next_print = monotonic_s() + 0.5;
    std::printf("---- %.1f s\n%-4s %8s %8s %8s %4s  %-18s %9s %9s  %s\n", monotonic_s() - start, "id", "x_m", "y_m",
                "hdg_deg", "cams", "mode", "pose_age", "state_age", "link");
    std::set<int> ids;
    for (const auto& [id, s] : states) ids.insert(id);
    for (const auto& [id, p] : poses) ids.insert(id);
    for (int id : ids) {
      const auto st = states.find(id);
      const auto ps = poses.find(id);
      const double state_age = st == states.end() ? 1e9 : monotonic_s() - st->second.second;
      const bool lost = state_age > 1.0;
      const bus::RobotPose* pose = ps != poses.end() ? &ps->second.first.pose : nullptr;
      std::printf("%-4d %8.3f %8.3f %8.1f %4d  %-18s %9.3f %9.3f  %s\n", id, pose ? pose->x_m : kNaN,
                  pose ? pose->y_m : kNaN, pose ? pose->heading_rad * 180.0 / kPi : kNaN,
                  ps != poses.end() ? ps->second.first.cameras : 0,
                  st != states.end() ? std::string(bus::to_string(st->second.first.mode)).c_str() : "-",
                  st != states.end() ? st->second.first.pose_age_s : kNaN, state_age > 1e8 ? kNaN : state_age,
                  lost ? "LOST" : "ok");
    }
    print_cameras(clocks, fusion.poses());
    std::fflush(stdout);
  }
  return kExitOk;
}

int wait_for(const Options& o, int robot, const std::string& mode) {
  zmq::context_t ctx(1);
  bus::Subscriber sub(ctx, o.backend);
  sub.subscribe(bus::state_topic(static_cast<std::uint16_t>(robot)));
  const double start = monotonic_s();
  double next_report = start + 5.0;
  std::string last_mode = "(no state yet)";
  bool heard = false;
  while (!stop_requested() && monotonic_s() - start < o.timeout_s) {
    if (auto r = sub.receive(100ms)) {
      if (const auto* s = std::get_if<bus::RobotState>(&r->message)) {
        heard = true;
        last_mode = std::string(bus::to_string(s->mode));
        if (last_mode == mode) {
          std::printf("robot %d is %s after %.1f s\n", robot, mode.c_str(), monotonic_s() - start);
          return kExitOk;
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
  if (!heard)
    std::fprintf(stderr,
                 "swarmctl: no state heard from robot %d on %s within %.0f s: is the broker address right "
                 "(--backend)? is robot %d running and on that broker?\n",
                 robot, o.backend.c_str(), o.timeout_s, robot);
  else
    std::fprintf(stderr, "swarmctl: robot %d not %s within %.0f s (last mode: %s)\n", robot, mode.c_str(), o.timeout_s,
                 last_mode.c_str());
  return kExitFailed;
}

}  // namespace jetswarm::swarmctl
