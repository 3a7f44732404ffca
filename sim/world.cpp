#include "jetswarm/sim/world.hpp"

#include <spdlog/spdlog.h>
#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/control/wheels.hpp"
#ifdef JETSWARM_WITH_RENDER
#include "jetswarm/sim/rendered_camera.hpp"
#endif

namespace jetswarm::sim {

namespace {

double monotonic_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::atomic<bool> g_stop{false};
extern "C" void on_stop_signal(int /*signo*/) { g_stop.store(true); }

}  // namespace

World::World(const Scenario& scenario, double start_s)
    : sc_(scenario), wheels_(scenario.robots.size()), now_s_(start_s), next_capture_s_(start_s), rng_(scenario.seed) {
  for (const auto& r : sc_.robots) truth_.push_back(r.start);
}

void World::set_wheels(int id, double left_mps, double right_mps, double now_s) {
  for (std::size_t i = 0; i < sc_.robots.size(); ++i)
    if (sc_.robots[i].id == id) wheels_[i] = {left_mps, right_mps, now_s};
}

double motor_speed_mps(double duty, double gain, double dead_band_duty, double max_mps) {
  const double above = std::min(std::abs(duty), 1.0) - dead_band_duty;
  if (!(above > 0.0)) return 0.0;
  return std::copysign(std::min(kMotorMpsPerDuty * gain * above, max_mps), duty);
}

void World::set_wheel_duties(int id, double left_duty, double right_duty, double now_s) {
  for (std::size_t i = 0; i < sc_.robots.size(); ++i)
    if (sc_.robots[i].id == id) wheels_[i] = {left_duty, right_duty, now_s, true};
}

void World::advance_to(double now_s) {
  const double dt = now_s - now_s_;
  if (dt <= 0.0) return;
  for (std::size_t i = 0; i < truth_.size(); ++i) {
    const auto& r = sc_.robots[i];
    const bool silent = now_s - wheels_[i].stamp_s > wheel_timeout_s;
    const auto& w = wheels_[i];
    double l = 0.0;
    double rr = 0.0;
    if (!silent && w.duties) {
      l = motor_speed_mps(w.left_mps, r.left_gain, r.left_dead_band_duty, r.left_max_mps);
      rr = motor_speed_mps(w.right_mps, r.right_gain, r.right_dead_band_duty, r.right_max_mps);
    } else if (!silent) {
      l = r.left_gain * w.left_mps;
      rr = r.right_gain * w.right_mps;
    }
    const double half_separation_m = r.half_separation_m.value_or(sc_.robot.half_separation_m);
    truth_[i] = integrate_unicycle(truth_[i], control::from_wheels(l, rr, half_separation_m), dt);
  }
  now_s_ = now_s;
}

std::vector<World::Frame> World::frames_due(double now_s) {
  const auto& cam = sc_.camera;
  // A camera does not queue the frames a slow host missed (--render on a loaded machine): skip them.
  if (next_capture_s_ < now_s - 2.0 / cam.rate_hz) {
    const auto missed = static_cast<std::uint64_t>((now_s - next_capture_s_) * cam.rate_hz);
    dropped_ += missed;
    frame_seq_ += missed;
    next_capture_s_ += static_cast<double>(missed) / cam.rate_hz;
  }
  while (next_capture_s_ <= now_s) {
    // Captured "now" (the caller advances the world in small steps, so the truth is at most one step old).
    const double capture = next_capture_s_;
    next_capture_s_ += 1.0 / cam.rate_hz;
    const std::uint64_t seq = ++frame_seq_;
    if (uniform_(rng_) < cam.drop_probability) {
      ++dropped_;
      continue;
    }
    Frame f;
    f.deliver_s = capture + cam.latency_s + cam.jitter_s * uniform_(rng_);
    f.measured.frame_seq = f.truth.frame_seq = seq;
    f.measured.capture_time_s = f.truth.capture_time_s = capture;
    for (std::size_t i = 0; i < truth_.size(); ++i) {
      bus::RobotPose t;
      t.id = static_cast<std::uint16_t>(sc_.robots[i].id);
      t.x_m = truth_[i].x_m;
      t.y_m = truth_[i].y_m;
      t.heading_rad = truth_[i].heading_rad;
      t.quality = 1.0;
      f.truth.robots.push_back(t);
      bus::RobotPose m = t;
      m.x_m += cam.noise_xy_m * gauss_(rng_);
      m.y_m += cam.noise_xy_m * gauss_(rng_);
      m.heading_rad = wrap_angle(m.heading_rad + cam.noise_heading_rad * gauss_(rng_));
      f.measured.robots.push_back(m);
    }
    // Jitter may reorder deliveries: keep the queue sorted by delivery time.
    auto at = in_flight_.end();
    while (at != in_flight_.begin() && std::prev(at)->deliver_s > f.deliver_s) --at;
    in_flight_.insert(at, std::move(f));
  }
  std::vector<Frame> due;
  while (!in_flight_.empty() && in_flight_.front().deliver_s <= now_s) {
    due.push_back(std::move(in_flight_.front()));
    in_flight_.pop_front();
  }
  return due;
}

bus::Obstacles World::obstacles(double now_s) const {
  bus::Obstacles o;
  o.stamp_s = now_s;
  for (const auto& c : sc_.obstacles) o.circles.push_back({c.center.x(), c.center.y(), c.radius_m});
  return o;
}

std::string robot_config_toml(const Scenario& sc, int id, const std::string& frontend, const std::string& backend) {
  const auto& p = sc.robot;
  const auto& a = sc.leader_params.avoidance;
  const auto& g = sc.formation_gains;
  std::ostringstream os;
  os.precision(12);
  os << "# swarm-fw config for robot " << id << " of scenario " << sc.file << " (written by swarm-sim world)\n"
     << "[robot]\nid = " << id << "\nclock = \"shared\"\n\n"
     << "[bus]\nfrontend = \"" << frontend << "\"\nbackend = \"" << backend << "\"\n\n"
     << "[board]\ntype = \"sim\"\n\n"
     << "[control]\nrate_hz = " << sc.timing.control_rate_hz << "\nhalf_separation_m = " << p.half_separation_m
     << "\nmax_wheel_speed_mps = " << p.max_wheel_speed_mps << "\noffset_d_m = " << p.offset_d_m
     << "\npose_timeout_s = " << p.pose_timeout_s << "\nleader_timeout_s = " << p.leader_timeout_s
     << "\nk_l_per_s = " << g.k_l_per_s << "\nk_psi_per_s = " << g.k_psi_per_s << "\nki_l_per_s2 = " << g.ki_l_per_s2
     << "\nki_psi_per_s2 = " << g.ki_psi_per_s2 << "\nrobot_radius_m = " << a.robot_radius_m
     << "\ndelta_m = " << a.delta_m << "\n\n"
     << "[safety]\nenabled = " << (p.safety.enabled ? "true" : "false")
     << "\nsafety_distance_m = " << p.safety.safety_distance_m << "\nbody_radius_m = " << sc.body_radius_m << "\n";
  return os.str();
}

int run_world(const Scenario& sc, const WorldOptions& opt) {
  std::signal(SIGINT, on_stop_signal);
  std::signal(SIGTERM, on_stop_signal);
  if (!opt.robot_configs_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(opt.robot_configs_dir, ec);
    for (const auto& r : sc.robots) {
      const auto path = std::filesystem::path(opt.robot_configs_dir) / ("robot_" + std::to_string(r.id) + ".toml");
      std::ofstream out(path);
      out << robot_config_toml(sc, r.id, opt.frontend, opt.backend);
      if (!out) {
        spdlog::error("cannot write {}", path.string());
        return 1;
      }
    }
  }
  zmq::context_t ctx(1);
  bus::Publisher pub(ctx, opt.frontend);
  bus::Subscriber sub(ctx, opt.backend);
  sub.subscribe(bus::kWheelsPrefix);

#ifdef JETSWARM_WITH_RENDER
  std::unique_ptr<RenderedCamera> camera;
  if (opt.render) {
    camera = std::make_unique<RenderedCamera>(sc);
    spdlog::info("--render: {}; poses come from the vision pipeline", camera->describe());
  }
#else
  if (opt.render) {
    spdlog::error("--render needs the vision library (OpenCV); this build has none");
    return 2;
  }
#endif
  double render_sum_s = 0.0;
  double detect_sum_s = 0.0;
  const double start = monotonic_s();
  World world(sc, start);
  double next_obstacles = start;
  double next_report = start + 5.0;
  std::uint64_t frames = 0;
  spdlog::info("world '{}': {} robots, camera {:.0f} Hz, latency {:.0f} ms, publishing at {}", sc.name,
               sc.robots.size(), sc.camera.rate_hz, sc.camera.latency_s * 1e3, opt.frontend);
  while (!g_stop.load()) {
    const double now0 = monotonic_s();
    if (opt.duration_s && now0 - start > *opt.duration_s) break;
    bus::Latest latest;
    try {
      latest = sub.poll_latest(std::chrono::milliseconds(1));
    } catch (const zmq::error_t& e) {
      if (e.num() != EINTR) throw;
      continue;
    }
    const double now = monotonic_s();
    for (const auto& [topic, msg] : latest)
      if (const auto* w = std::get_if<bus::Wheels>(&msg)) {
        if (w->left_duty && w->right_duty) {
          world.set_wheel_duties(w->id, *w->left_duty, *w->right_duty, now);
        } else {
          world.set_wheels(w->id, w->left_mps, w->right_mps, now);
        }
      }
    world.advance_to(now);
    for (auto& f : world.frames_due(now)) {
#ifdef JETSWARM_WITH_RENDER
      if (camera) {
        f.measured = camera->capture(f.truth);
        render_sum_s += camera->last_render_time_s();
        detect_sum_s += camera->last_process_time_s();
        if (camera->obstacles_changed()) pub.publish(camera->obstacles());
      }
#endif
      pub.publish(f.measured);
      pub.publish_raw(kTruthTopic, bus::encode(f.truth));
      ++frames;
    }
    if (now >= next_obstacles) {  // latched by the broker; repeated so a broker restart gets it again
#ifdef JETSWARM_WITH_RENDER
      pub.publish(camera ? camera->obstacles() : world.obstacles(now));
#else
      pub.publish(world.obstacles(now));
#endif
      next_obstacles = now + 1.0;
    }
    if (now >= next_report) {
      spdlog::info("world: {:.0f} s, {} frames published, {} dropped", now - start, frames, world.frames_dropped());
      if (opt.render && frames > 0)
        spdlog::info("render {:.1f} ms, detect {:.2f} ms per frame (mean)",
                     1e3 * render_sum_s / static_cast<double>(frames),
                     1e3 * detect_sum_s / static_cast<double>(frames));
      next_report = now + 5.0;
    }
  }
  spdlog::info("world stopped after {:.1f} s", monotonic_s() - start);
  return 0;
}

}  // namespace jetswarm::sim
