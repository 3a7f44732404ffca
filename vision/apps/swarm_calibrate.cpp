// swarm-calibrate: camera intrinsics from chessboard views, and the floor frame from known floor points
// or ArUco markers (docs/VISION.md, "Calibrate"). Each subcommand is registered by one add_*_command
// call; the work is in jetswarm_vision_cli (vision/src/cli_calibrate.cpp).
#include <CLI/CLI.hpp>

#include "jetswarm/command_line.hpp"
#include "jetswarm/vision/cli.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "swarm-calibrate: the two calibrations swarm-vision needs (docs/VISION.md, \"Calibrate\").\n\n"
      "  swarm-calibrate intrinsics --board 9x6 --square 0.025 --out camera.yml photos/*.jpg\n"
      "      lens and sensor from 15-25 chessboard photos (inner corners, as OpenCV counts them)\n"
      "  swarm-calibrate intrinsics --board 9x6 --square 0.025 --out camera.yml --camera 0\n"
      "      the same from the live camera (space keeps a view)\n"
      "  swarm-calibrate floor --calibration camera.yml --points marks.toml --image floor.png --out floor.yml\n"
      "      where the camera hangs, from 4 or more floor points with known coordinates\n"
      "  swarm-calibrate floor --calibration camera.yml --aruco markers.toml --camera 0 --out floor.yml\n"
      "      the same from ArUco markers laid at known floor positions"};
  jetswarm::vision::CalibrateCliContext context;
  jetswarm::vision::add_calibrate_options(app, context);
  jetswarm::vision::add_intrinsics_command(app, context);
  jetswarm::vision::add_floor_command(app, context);
  if (const auto done = jetswarm::parse_command_line(app, argc, argv)) return *done;
  return jetswarm::vision::run_calibrate(context);
}
