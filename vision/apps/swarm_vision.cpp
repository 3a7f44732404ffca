// swarm-vision: overhead camera -> robot poses and obstacles on the bus (docs/VISION.md). Each
// subcommand is registered by one add_*_command call; the work is in jetswarm_vision_cli (vision/src/cli_vision.cpp).
#include <CLI/CLI.hpp>

#include "jetswarm/command_line.hpp"
#include "jetswarm/vision/cli.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "swarm-vision: finds the robots' tags in an overhead camera's frames and publishes every robot's pose\n"
      "(metres and radians on the floor) and the obstacles through swarm-broker. docs/VISION.md explains\n"
      "mounting, tags, calibration (swarm-calibrate) and colour tuning.\n\n"
      "  swarm-vision --config vision.toml             run on the configured camera\n"
      "  swarm-vision --config vision.toml --show      ... with a window of what it sees\n"
      "  swarm-vision --config vision.toml --source run1/   replay a folder of images (or a video)\n"
      "  swarm-vision tune --config vision.toml        set the HSV thresholds with trackbars\n"
      "  swarm-vision check --config vision.toml       load and check every file, then exit\n"
      "  swarm-vision cameras                          list the V4L2 cameras and their modes"};
  jetswarm::vision::VisionCliContext context;
  jetswarm::vision::add_vision_options(app, context);
  jetswarm::vision::add_run_command(app, context);
  jetswarm::vision::add_tune_command(app, context);
  jetswarm::vision::add_check_command(app, context);
  jetswarm::vision::add_cameras_command(app, context);
  if (const auto done = jetswarm::parse_command_line(app, argc, argv)) return *done;
  return jetswarm::vision::run_vision(context);
}
