// swarm-vision: overhead camera -> robot poses and obstacles on the bus (docs/VISION.md). Each
// subcommand is registered by one add_*_command call; the work is in jetswarm_vision_cli (vision/src/cli_vision.cpp).
#include <CLI/CLI.hpp>

#include "jetswarm/command_line.hpp"
#include "jetswarm/vision/cli.hpp"

int main(int argc, char** argv) {
  namespace vision = jetswarm::vision;
  CLI::App app{R"(swarm-vision: finds the robots' tags in an overhead camera's frames and publishes every robot's pose
(metres and radians on the floor) and the obstacles through swarm-broker. docs/VISION.md explains
mounting, tags, calibration (swarm-calibrate) and colour tuning.

  swarm-vision --config vision.toml             run on the configured camera
  swarm-vision --config vision.toml --show      ... with a window of what it sees
  swarm-vision --config vision.toml --source run1/   replay a folder of images (or a video)
  swarm-vision tune --config vision.toml        set the HSV thresholds with trackbars
  swarm-vision check --config vision.toml       load and check every file, then exit
  swarm-vision cameras                          list the V4L2 cameras and their modes)"};
  vision::VisionCliContext context;
  return jetswarm::run_command_line(argc, argv, app, context,
                                    {vision::add_vision_options, vision::add_run_command, vision::add_tune_command,
                                     vision::add_check_command, vision::add_cameras_command},
                                    vision::run_vision);
}
