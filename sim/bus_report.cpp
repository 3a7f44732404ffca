#include "jetswarm/sim/bus_report.hpp"

#include <cmath>
#include <map>

#include "jetswarm/bus/fusion.hpp"
#include "jetswarm/bus/messages.hpp"
#include "jetswarm/sim/world.hpp"

namespace jetswarm::sim {

namespace {

control::Mode from_bus(bus::Mode m) {
  switch (m) {
    case bus::Mode::idle: return control::Mode::Idle;
    case bus::Mode::tracking: return control::Mode::Tracking;
    case bus::Mode::going_to_goal: return control::Mode::GoingToGoal;
    case bus::Mode::avoiding: return control::Mode::Avoiding;
    case bus::Mode::goal_reached: return control::Mode::GoalReached;
    case bus::Mode::unreachable: return control::Mode::Unreachable;
    case bus::Mode::formation: return control::Mode::Formation;
    case bus::Mode::formation_fallback: return control::Mode::FormationFallback;
    case bus::Mode::stale: return control::Mode::Stale;
    case bus::Mode::estop: return control::Mode::Estop;
    case bus::Mode::external: return control::Mode::External;
    case bus::Mode::external_waiting: return control::Mode::ExternalWaiting;
  }
  return control::Mode::Idle;
}

}  // namespace

std::vector<Sample> samples_from_bus(const Scenario& sc, const std::vector<BusRecord>& records) {
  bool have_truth = false;
  for (const auto& r : records) have_truth = have_truth || r.topic == kTruthTopic;
  const std::string pose_topic = have_truth ? std::string(kTruthTopic) : std::string(bus::kPosesTopic);

  const std::size_t n = sc.robots.size();
  std::map<int, std::size_t> index;
  for (std::size_t i = 0; i < n; ++i) index[sc.robots[i].id] = i;
  std::vector<Sample::Robot> current(n);
  std::vector<Pose2> truth(n);
  for (std::size_t i = 0; i < n; ++i) truth[i] = sc.robots[i].start;
  std::vector<Pose2> previous = truth;
  std::vector<Sample> samples;
  std::optional<double> t0;
  double last_t = 0.0;
  bus::FrameFusion fusion;

  for (const auto& r : records) {
    const bus::Bytes bytes(r.payload.data(), r.payload.size());
    if (r.topic.starts_with(bus::kStatePrefix)) {
      const auto s = bus::decode<bus::RobotState>(bytes);
      if (!s) continue;
      const auto it = index.find(s.value().id);
      if (it == index.end()) continue;
      auto& rb = current[it->second];
      rb.mode = from_bus(s.value().mode);
      rb.applied = {s.value().v_mps, s.value().w_radps};
      rb.left_mps = s.value().left_mps;
      rb.right_mps = s.value().right_mps;
      continue;
    }
    if (r.topic != pose_topic) continue;
    const auto p = bus::decode<bus::Poses>(bytes);
    if (!p) continue;
    if (!t0) t0 = p.value().capture_time_s;
    const double t = p.value().capture_time_s - *t0;
    // The truth is one frame of the world; camera frames (no truth recorded) are fused as the robots fuse
    // them: one pose per robot however many cameras see it (bus/fusion.hpp).
    const auto take = [&](const bus::RobotPose& rp) {
      const auto it = index.find(rp.id);
      if (it != index.end() && !rp.lost) truth[it->second] = {rp.x_m, rp.y_m, rp.heading_rad};
    };
    if (have_truth) {
      for (const auto& rp : p.value().robots) take(rp);
    } else {
      for (const auto& f : fusion.take(p.value())) take(f.pose);
    }
    Sample s;
    s.t_s = t;
    for (std::size_t i = 0; i < n; ++i) {
      Sample::Robot rb = current[i];
      rb.truth = truth[i];
      s.robots.push_back(rb);
    }
    const double dt = t - last_t;
    for (const auto& g : sc.groups) {
      const std::size_t li = index.at(g.leader_id);
      s.leader_speed_mps.push_back(
          dt > 0.0 && !samples.empty() ? (truth[li].position() - previous[li].position()).norm() / dt : 0.0);
    }
    for (std::size_t g = 0; g < sc.groups.size(); ++g)
      if (sc.groups[g].formation)
        for (const auto& spec : sc.groups[g].formation->followers)
          s.followers.push_back(measure_follower(spec, g, sc, truth));
    samples.push_back(std::move(s));
    previous = truth;
    last_t = t;
  }
  return samples;
}

std::map<int, std::optional<std::string>> groups_from_bus(const std::vector<BusRecord>& records) {
  std::map<int, std::optional<std::string>> groups;
  for (const auto& r : records) {
    if (!r.topic.starts_with(bus::kStatePrefix)) continue;
    if (const auto s = bus::decode<bus::RobotState>(bus::Bytes(r.payload.data(), r.payload.size())))
      groups[s.value().id] = s.value().group;
  }
  return groups;
}

std::vector<std::string> group_mismatches(const Scenario& sc, const std::map<int, std::optional<std::string>>& on_bus) {
  const auto shown = [](const std::optional<std::string>& g) {
    return g ? "group '" + *g + "'" : std::string("no group");
  };
  std::vector<std::string> out;
  for (const auto& g : sc.groups)
    for (int id : g.members()) {
      const auto it = on_bus.find(id);
      if (it == on_bus.end())
        out.push_back("robot " + std::to_string(id) + ": no state recorded (the scenario puts it in group '" + g.name +
                      "')");
      else if (it->second != g.name)
        out.push_back("robot " + std::to_string(id) + ": in " + shown(it->second) + " on the bus, in group '" + g.name +
                      "' in the scenario");
    }
  return out;
}

}  // namespace jetswarm::sim
