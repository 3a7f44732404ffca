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

int run_world(const Scenario& sc, const WorldOptions& opt) {
  install_stop_signal_handlers();
  if (!opt.frames_bind.empty() && !opt.render) {
    spdlog::error("--frames-bind is for --render (the frames of the rendered cameras)");
    return 2;
  }
  if (!opt.camera_configs_dir.empty() && opt.frames_bind.empty()) {
    spdlog::error("--camera-configs needs --frames-bind (the configs read the frames from there)");
    return 2;
  }
  // --frames-bind: the swarm-vision processes publish the poses and obstacles (it needs --render, checked above).
  const bool vision_processes = !opt.frames_bind.empty();
  zmq::context_t ctx(1);
  // Bound before the robot configs are written: they carry its endpoint (an ephemeral port resolved).
  std::optional<bus::Subscriber> wheels_sub;
  if (!opt.wheels_bind.empty()) {
    auto o = bus::SocketOptions::bound();
    o.receive_hwm = 100000;  // every robot's commands between two polls; poll_latest keeps the newest of each
    try {
      wheels_sub.emplace(ctx, opt.wheels_bind, o);
    } catch (const zmq::error_t& e) {
      spdlog::error("cannot bind --wheels-bind '{}': {}", opt.wheels_bind, e.what());
      return 2;
    }
    wheels_sub->subscribe(bus::kWheelsPrefix);
    spdlog::info("wheels from the sim boards at {} (direct, not through the broker)", wheels_sub->endpoint());
  }
  const std::string wheels_endpoint = wheels_sub ? wheels_sub->endpoint() : std::string();
  if (!opt.robot_configs_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(opt.robot_configs_dir, ec);
    for (const auto& r : sc.robots) {
      const auto path = std::filesystem::path(opt.robot_configs_dir) / ("robot_" + std::to_string(r.id) + ".toml");
      std::ofstream out(path);
      out << robot_config_toml(sc, r.id, opt.frontend, opt.backend, wheels_endpoint);
      if (!out) {
        spdlog::error("cannot write {}", path.string());
        return 1;
      }
    }
  }
  bus::Publisher pub(ctx, opt.frontend);
  bus::Subscriber sub(ctx, opt.backend);
  sub.subscribe(bus::kWheelsPrefix);

  // Several cameras (--render): each renders and detects on its own (its own pipeline, as one swarm-vision per
  // camera), at [camera] rate_hz each, their frames staggered evenly over a period: not synchronised. The world
  // ticks at the cameras' combined rate and hands its frames round. --frames-bind: the world only renders, and
  // each camera's frames go to its own swarm-vision process over the frame stream (vision/frame_stream.hpp).
  Scenario world_sc = sc;
#ifdef JETSWARM_WITH_RENDER
  std::vector<std::unique_ptr<RenderedCamera>> cameras;
  std::optional<vision::FramePublisher> frames_out;  // --frames-bind: the cameras' frames go to swarm-vision
  if (opt.render) {
    if (!opt.frames_bind.empty()) {
      try {
        frames_out.emplace(ctx, opt.frames_bind);
      } catch (const zmq::error_t& e) {
        spdlog::error("--frames-bind {}: {}", opt.frames_bind, e.what());
        return 1;
      }
    }
    const auto all = render_cameras(sc);
    for (const auto& c : all) {
      cameras.push_back(std::make_unique<RenderedCamera>(sc, c, all));
      spdlog::info("--render: {}; poses come from {}", cameras.back()->describe(),
                   frames_out ? "its swarm-vision (frames on " + frames_out->endpoint() + ")" : "the vision pipeline");
    }
    world_sc.camera.rate_hz = sc.camera.rate_hz * static_cast<double>(cameras.size());
    if (!opt.camera_configs_dir.empty()) {
      for (const auto& camera : cameras) {
        const std::string source = "zmq:" + frames_out->endpoint() + "#" + std::to_string(camera->id());
        const auto path = camera->write_vision_config(opt.camera_configs_dir, source, opt.frontend);
        if (!path) {
          spdlog::error("{}", path.error().message);
          return 1;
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
  World world(world_sc, start);
  [[maybe_unused]] std::size_t next_camera = 0;  // --render: whose frame is next (unused without vision)
  double next_obstacles = start;
  double next_report = start + 5.0;
  std::uint64_t frames = 0;
  spdlog::info("world '{}': {} robots, camera {:.0f} Hz, latency {:.0f} ms, publishing at {}", sc.name,
               sc.robots.size(), world_sc.camera.rate_hz, sc.camera.latency_s * 1e3, opt.frontend);
  while (!stop_requested()) {
    const double now0 = monotonic_s();
    if (opt.duration_s && now0 - start > *opt.duration_s) break;
    bus::Latest latest;
    try {
      // With the direct link, the loop waits on it (the robots' commands) and drains the broker's without waiting.
      latest = (wheels_sub ? *wheels_sub : sub).poll_latest(std::chrono::milliseconds(1));
      if (wheels_sub) {
        for (const auto& e : sub.poll_latest(std::chrono::milliseconds(0))) latest.put(e.topic, e.message);
      }
    } catch (const zmq::error_t& e) {
      if (e.num() != EINTR) throw;
      continue;
    }
    const double now = monotonic_s();
    for (const auto& [topic, group, msg] : latest)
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
      if (!cameras.empty()) {
        auto& camera = *cameras[next_camera];
        next_camera = (next_camera + 1) % cameras.size();
        if (frames_out) {
          // The frame to the camera's swarm-vision, stamped with the truth's capture time; it publishes poses.
          const cv::Mat image = camera.render(f.truth);
          frames_out->publish({camera.id(), camera.frames(), f.truth.capture_time_s, image.cols, image.rows}, image);
        } else {
          f.measured = camera.capture(f.truth);
          detect_sum_s += camera.last_process_time_s();
          if (camera.obstacles_changed()) pub.publish(camera.obstacles());
        }
        render_sum_s += camera.last_render_time_s();
      }
#endif
      if (!vision_processes) pub.publish(f.measured);
      pub.publish_raw(kTruthTopic, bus::encode(f.truth));
      ++frames;
    }
    if (now >= next_obstacles) {  // latched by the broker; repeated so a broker restart gets it again
#ifdef JETSWARM_WITH_RENDER
      if (cameras.empty()) pub.publish(world.obstacles(now));
      if (!vision_processes)  // with --frames-bind each swarm-vision publishes its camera's list
        for (const auto& camera : cameras) pub.publish(camera->obstacles());  // each camera's own list
#else
      pub.publish(world.obstacles(now));
#endif
      next_obstacles = now + 1.0;
    }
    if (now >= next_report) {
      spdlog::info("world: {:.0f} s, {} frames published, {} dropped", now - start, frames, world.frames_dropped());
      if (opt.render && frames > 0)
        spdlog::info("render {:.1f} ms, detect {:.2f} ms per frame (mean){}",
                     1e3 * render_sum_s / static_cast<double>(frames), 1e3 * detect_sum_s / static_cast<double>(frames),
                     vision_processes ? " (detection: in the swarm-vision processes)" : "");
      next_report = now + 5.0;
    }
  }
  spdlog::info("world stopped after {:.1f} s", monotonic_s() - start);
  return 0;
}

}  // namespace jetswarm::sim
