// swarm-calibrate: camera intrinsics from chessboard views, and the floor frame from known floor points
// or ArUco markers (docs/VISION.md, "Calibrate"). Each subcommand is registered by one add_*_command
// call; the work is in jetswarm_vision_cli (vision/src/cli_calibrate.cpp).
#include <CLI/CLI.hpp>

#include "jetswarm/command_line.hpp"
#include "jetswarm/vision/cli.hpp"

int main(int argc, char** argv) {
  namespace vision = jetswarm::vision;
  CLI::App app{R"(swarm-calibrate: the two calibrations swarm-vision needs (docs/VISION.md, "Calibrate").

  swarm-calibrate intrinsics --board 9x6 --square 0.025 --out camera.yml photos/*.jpg
      lens and sensor from 15-25 chessboard photos (inner corners, as OpenCV counts them)
  swarm-calibrate intrinsics --board 9x6 --square 0.025 --out camera.yml --camera 0
      the same from the live camera (space keeps a view)
  swarm-calibrate floor --calibration camera.yml --points marks.toml --image floor.png --out floor.yml
      where the camera hangs, from 4 or more floor points with known coordinates
  swarm-calibrate floor --calibration camera.yml --aruco markers.toml --camera 0 --out floor.yml
      the same from ArUco markers laid at known floor positions)"};
  vision::CalibrateCliContext context;
  return jetswarm::run_command_line(
      argc, argv, app, context,
      {vision::add_calibrate_options, vision::add_intrinsics_command, vision::add_floor_command},
      vision::run_calibrate);
}
