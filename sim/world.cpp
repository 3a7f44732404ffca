#include "jetswarm/sim/world.hpp"

#include <spdlog/spdlog.h>
#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/control/wheels.hpp"
#include "jetswarm/fw/run_config.hpp"
#include "jetswarm/stop_signal.hpp"
#include "jetswarm/time.hpp"
#ifdef JETSWARM_WITH_RENDER
#include "jetswarm/sim/rendered_camera.hpp"
#include "jetswarm/vision/frame_stream.hpp"
#endif

namespace jetswarm::sim {

std::string robot_config_toml(const Scenario& sc, int id, const std::string& frontend, const std::string& backend,
                              const std::string& wheels_endpoint) {
  // Every robot-side setting of the scenario, written by the robot's own writer (one table of keys): what
  // the scenario sets is what the swarm-fw processes run.
  fw::RunConfig c;
  c.app.id = id;
  c.app.clock = fw::ClockSync::Mode::shared;
  c.frontend = frontend;
  c.backend = backend;
  c.wheels_endpoint = wheels_endpoint;
  c.board.kind = fw::BoardKind::sim;
  c.app.control = sc.control;
  return fw::write_run_config_toml(c, "swarm-fw config for robot " + std::to_string(id) + " of scenario " + sc.file +
                                          " (written by swarm-sim world)");
}

namespace {

// The option pairs that only go together; 0 when they are fine, else the exit status (bad input).
int check_options(const WorldOptions& opt) {
  if (!opt.frames_bind.empty() && !opt.render) {
    spdlog::error("--frames-bind is for --render (the frames of the rendered cameras)");
    return 2;
  }
  if (!opt.camera_configs_dir.empty() && opt.frames_bind.empty()) {
    spdlog::error("--camera-configs needs --frames-bind (the configs read the frames from there)");
    return 2;
  }
#ifndef JETSWARM_WITH_RENDER
  if (opt.render) {
    spdlog::error("--render needs the vision library (OpenCV); this build has none");
    return 2;
  }
#endif
  return 0;
}

// --wheels-bind: the sim boards' direct link, bound before the robot configs are written (they carry its
// endpoint, an ephemeral port resolved). False when it cannot bind.
bool bind_wheels(zmq::context_t& ctx, const std::string& endpoint, std::optional<bus::Subscriber>& wheels) {
  if (endpoint.empty()) return true;
  auto o = bus::SocketOptions::bound();
  o.receive_hwm = 100000;  // every robot's commands between two polls; poll_latest keeps the newest of each
  try {
    wheels.emplace(ctx, endpoint, o);
  } catch (const zmq::error_t& e) {
    spdlog::error("cannot bind --wheels-bind '{}': {}", endpoint, e.what());
    return false;
  }
  wheels->subscribe(bus::kWheelsPrefix);
  spdlog::info("wheels from the sim boards at {} (direct, not through the broker)", wheels->endpoint());
  return true;
}

bool write_robot_configs(const Scenario& sc, const WorldOptions& opt, const std::string& wheels_endpoint) {
  if (opt.robot_configs_dir.empty()) return true;
  std::error_code ec;
  std::filesystem::create_directories(opt.robot_configs_dir, ec);
  for (const auto& r : sc.robots) {
    const auto path = std::filesystem::path(opt.robot_configs_dir) / ("robot_" + std::to_string(r.id) + ".toml");
    std::ofstream out(path);
    out << robot_config_toml(sc, r.id, opt.frontend, opt.backend, wheels_endpoint);
    if (!out) {
      spdlog::error("cannot write {}", path.string());
      return false;
    }
  }
  return true;
}

#ifdef JETSWARM_WITH_RENDER
// Several cameras (--render): each renders and detects on its own (its own pipeline, as one swarm-vision per
// camera), at [camera] rate_hz each, their frames staggered evenly over a period: not synchronised. The world
// ticks at the cameras' combined rate and hands its frames round. --frames-bind: the world only renders, and
// each camera's frames go to its own swarm-vision process over the frame stream (vision/frame_stream.hpp).
struct Cameras {
  std::vector<std::unique_ptr<RenderedCamera>> list;
  std::optional<vision::FramePublisher> frames_out;  // --frames-bind: the cameras' frames go to swarm-vision
  std::size_t next = 0;                              // whose frame is next

  // False (logged) when the frame socket or a camera's config cannot be made.
  bool open(zmq::context_t& ctx, const Scenario& sc, const WorldOptions& opt) {
    if (!opt.render) return true;
    if (!opt.frames_bind.empty()) {
      try {
        frames_out.emplace(ctx, opt.frames_bind);
      } catch (const zmq::error_t& e) {
        spdlog::error("--frames-bind {}: {}", opt.frames_bind, e.what());
        return false;
      }
    }
    const auto all = render_cameras(sc);
    for (const auto& c : all) {
      list.push_back(std::make_unique<RenderedCamera>(sc, c, all));
      spdlog::info("--render: {}; poses come from {}", list.back()->describe(),
                   frames_out ? "its swarm-vision (frames on " + frames_out->endpoint() + ")" : "the vision pipeline");
    }
    return write_vision_configs(opt);
  }

  bool write_vision_configs(const WorldOptions& opt) {
    if (!opt.camera_configs_dir.empty()) {
      for (const auto& camera : list) {
        const std::string source = "zmq:" + frames_out->endpoint() + "#" + std::to_string(camera->id());
        const auto path = camera->write_vision_config(opt.camera_configs_dir, source, opt.frontend);
        if (!path) {
          spdlog::error("{}", path.error().message);
          return false;
        }
        spdlog::info("camera {}: swarm-vision --config {}", camera->id(), path.value());
      }
    }
    // After the configs: whoever reads this line may start the swarm-vision processes at once.
    if (frames_out) {
      spdlog::info("frames {}", frames_out->endpoint());
      std::printf("frames %s\n", frames_out->endpoint().c_str());
      std::fflush(stdout);
    }
    return true;
  }
};
#else
struct Cameras {  // no vision library: --render is refused by check_options
  bool open(zmq::context_t&, const Scenario&, const WorldOptions&) { return true; }
};
#endif

// The world in real time: the robots' wheel commands in, the camera's frames (and truth) and the obstacles out.
class WorldLoop {
 public:
  WorldLoop(const Scenario& sc, const WorldOptions& opt, zmq::context_t& ctx, std::optional<bus::Subscriber>& wheels,
            Cameras& cameras)
      : sc_(sc),
        opt_(opt),
        wheels_(wheels),
        cameras_(cameras),
        pub_(ctx, opt.frontend),
        sub_(ctx, opt.backend),
        world_sc_(with_camera_rate(sc, cameras)),
        start_(monotonic_s()),
        world_(world_sc_, start_) {
    sub_.subscribe(bus::kWheelsPrefix);
  }

  int run() {
    spdlog::info("world '{}': {} robots, camera {:.0f} Hz, latency {:.0f} ms, publishing at {}", sc_.name,
                 sc_.robots.size(), world_sc_.camera.rate_hz, sc_.camera.latency_s * 1e3, opt_.frontend);
    while (!stop_requested()) {
      if (opt_.duration_s && monotonic_s() - start_ > *opt_.duration_s) break;
      if (!take_wheels()) continue;  // a signal: the loop condition sees a stop request
      const double now = monotonic_s();
      world_.advance_to(now);
      for (auto& f : world_.frames_due(now)) publish(f);
      publish_obstacles(now);
      report(now);
    }
    spdlog::info("world stopped after {:.1f} s", monotonic_s() - start_);
    return 0;
  }

 private:
  static Scenario with_camera_rate(const Scenario& sc, [[maybe_unused]] const Cameras& cameras) {
    Scenario s = sc;
#ifdef JETSWARM_WITH_RENDER
    if (!cameras.list.empty()) s.camera.rate_hz = sc.camera.rate_hz * static_cast<double>(cameras.list.size());
#endif
    return s;
  }
  // --frames-bind: the swarm-vision processes publish the poses and obstacles (it needs --render).
  bool vision_processes() const { return !opt_.frames_bind.empty(); }

  // Each robot's newest wheel command into the world. With the direct link the loop waits on it (the robots'
  // commands) and drains the broker's without waiting. False on a signal.
  bool take_wheels() {
    bus::Latest latest;
    try {
      latest = (wheels_ ? *wheels_ : sub_).poll_latest(std::chrono::milliseconds(1));
      if (wheels_)
        for (const auto& e : sub_.poll_latest(std::chrono::milliseconds(0))) latest.put(e.topic, e.message);
    } catch (const zmq::error_t& e) {
      if (e.num() != EINTR) throw;
      return false;
    }
    const double now = monotonic_s();
    for (const auto& [topic, group, msg] : latest)
      if (const auto* w = std::get_if<bus::Wheels>(&msg)) {
        if (w->left_duty && w->right_duty)
          world_.set_wheel_duties(w->id, *w->left_duty, *w->right_duty, now);
        else
          world_.set_wheels(w->id, w->left_mps, w->right_mps, now);
      }
    return true;
  }

  void publish(World::Frame& f) {
#ifdef JETSWARM_WITH_RENDER
    if (!cameras_.list.empty()) {
      auto& camera = *cameras_.list[cameras_.next];
      cameras_.next = (cameras_.next + 1) % cameras_.list.size();
      if (cameras_.frames_out) {
        // The frame to the camera's swarm-vision, stamped with the truth's capture time; it publishes poses.
        const cv::Mat image = camera.render(f.truth);
        cameras_.frames_out->publish({camera.id(), camera.frames(), f.truth.capture_time_s, image.cols, image.rows},
                                     image);
      } else {
        f.measured = camera.capture(f.truth);
        detect_sum_s_ += camera.last_process_time_s();
        if (camera.obstacles_changed()) pub_.publish(camera.obstacles());
      }
      render_sum_s_ += camera.last_render_time_s();
    }
#endif
    if (!vision_processes()) pub_.publish(f.measured);
    pub_.publish_raw(kTruthTopic, bus::encode(f.truth));
    ++frames_;
  }

  void publish_obstacles(double now) {  // latched by the broker; repeated so a broker restart gets it again
    if (now < next_obstacles_) return;
#ifdef JETSWARM_WITH_RENDER
    if (cameras_.list.empty()) pub_.publish(world_.obstacles(now));
    if (!vision_processes())  // with --frames-bind each swarm-vision publishes its camera's list
      for (const auto& camera : cameras_.list) pub_.publish(camera->obstacles());  // each camera's own list
#else
    pub_.publish(world_.obstacles(now));
#endif
    next_obstacles_ = now + 1.0;
  }

  void report(double now) {
    if (now < next_report_) return;
    spdlog::info("world: {:.0f} s, {} frames published, {} dropped", now - start_, frames_, world_.frames_dropped());
    if (opt_.render && frames_ > 0)
      spdlog::info("render {:.1f} ms, detect {:.2f} ms per frame (mean){}",
                   1e3 * render_sum_s_ / static_cast<double>(frames_),
                   1e3 * detect_sum_s_ / static_cast<double>(frames_),
                   vision_processes() ? " (detection: in the swarm-vision processes)" : "");
    next_report_ = now + 5.0;
  }

  const Scenario& sc_;
  const WorldOptions& opt_;
  std::optional<bus::Subscriber>& wheels_;
  Cameras& cameras_;
  bus::Publisher pub_;
  bus::Subscriber sub_;
  Scenario world_sc_;
  double start_;
  World world_;
  double next_obstacles_ = start_;
  double next_report_ = start_ + 5.0;
  std::uint64_t frames_ = 0;
  double render_sum_s_ = 0.0;
  double detect_sum_s_ = 0.0;
};

}  // namespace

int run_world(const Scenario& sc, const WorldOptions& opt) {
  install_stop_signal_handlers();
  if (const int bad = check_options(opt)) return bad;
  zmq::context_t ctx(1);
  std::optional<bus::Subscriber> wheels;
  if (!bind_wheels(ctx, opt.wheels_bind, wheels)) return 2;
  if (!write_robot_configs(sc, opt, wheels ? wheels->endpoint() : std::string())) return 1;
  Cameras cameras;
  if (!cameras.open(ctx, sc, opt)) return 1;
  return WorldLoop(sc, opt, ctx, wheels, cameras).run();
}

}  // namespace jetswarm::sim
