// swarm-sim's world mode: the floor (floor.hpp) behind the bus for real swarm-fw processes. It takes the
// wheel commands robots publish (wheels/<id>/) and publishes camera frames (`poses`) and the obstacles
// exactly as swarm-vision would, and the ground truth on `sim/truth`.
#pragma once

#include <optional>
#include <string>

#include "jetswarm/sim/floor.hpp"

namespace jetswarm::sim {

struct WorldOptions {
  std::string frontend = "tcp://127.0.0.1:5555";
  std::string backend = "tcp://127.0.0.1:5556";
  std::optional<double> duration_s;  // default: run until SIGINT/SIGTERM
  std::string robot_configs_dir;     // write one swarm-fw config per robot here (sim board), then run
  bool render = false;               // draw frames and detect the robots with the vision pipeline
  // Bind a SUB socket here for the sim boards' wheels/<id>/ and write it into the robot configs as their
  // wheels_endpoint: a direct link, as a real robot's motor commands never leave the robot (an I2C bus, not
  // the Wi-Fi), so they do not load the broker and the recorder. Empty: they come through the broker.
  std::string wheels_bind;
  // --render: publish each camera's frames on a PUB socket bound here (vision/frame_stream.hpp) instead of
  // detecting in-process; one swarm-vision per camera then publishes its poses and obstacles. "": in-process.
  std::string frames_bind;
  std::string camera_configs_dir;  // --render: write each camera's swarm-vision config here first
};

/// Runs the world in real time on the bus until stopped. Returns an exit status.
int run_world(const Scenario& scenario, const WorldOptions& options);

/// A swarm-fw robot config (TOML) for one of the scenario's robots on the sim board.
/// `wheels_endpoint`: where its sim board sends wheels/<id>/ (empty: the frontend).
std::string robot_config_toml(const Scenario& sc, int id, const std::string& frontend, const std::string& backend,
                              const std::string& wheels_endpoint = "");

}  // namespace jetswarm::sim
