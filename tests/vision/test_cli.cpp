// swarm-vision's and swarm-calibrate's command lines in process: which command a command line
// chooses, and the option checks that end with a message and exit status 2 before any work.
#include <doctest/doctest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <string>
#include <vector>

#include "jetswarm/command_line.hpp"
#include "jetswarm/vision/cli.hpp"

using namespace jetswarm;
using namespace jetswarm::vision;

namespace {

// What a main builds: an app with these parts, parsed into a context.
template <class Context>
struct CommandLine {
  const char* program;
  CLI::App app;
  Context context;
  CommandLine(const char* program_name, std::initializer_list<CommandLinePart<Context>> parts) : program(program_name) {
    for (const auto add : parts) add(app, context);
  }
  std::optional<int> parse(std::vector<const char*> argv) {
    argv.insert(argv.begin(), program);
    return parse_command_line(app, static_cast<int>(argv.size()), argv.data());
  }
};

struct VisionCommandLine : CommandLine<VisionCliContext> {
  VisionCommandLine()
      : CommandLine("swarm-vision",
                    {add_vision_options, add_run_command, add_tune_command, add_check_command, add_cameras_command}) {}
};

struct CalibrateCommandLine : CommandLine<CalibrateCliContext> {
  CalibrateCommandLine()
      : CommandLine("swarm-calibrate", {add_calibrate_options, add_intrinsics_command, add_floor_command}) {}
};

// An existing file for the options that check for one (its content is never read here).
std::string existing_file() {
  const auto path = std::filesystem::temp_directory_path() / ("jetswarm-vision-cli-" + std::to_string(::getpid()));
  std::ofstream(path) << "\n";
  return path.string();
}

}  // namespace

TEST_CASE("swarm-vision runs the pipeline unless a subcommand is named, and takes --config on either side of it") {
  const std::string config = existing_file();
  {
    VisionCommandLine cl;
    REQUIRE_FALSE(cl.parse({"--config", config.c_str(), "--frames", "7"}));
    CHECK(cl.context.command == VisionCommand::run);
    CHECK(cl.context.max_frames == 7);
  }
  {
    VisionCommandLine cl;
    REQUIRE_FALSE(cl.parse({"run", "--frames", "7", "--no-pace"}));
    CHECK(cl.context.command == VisionCommand::run);
    CHECK(cl.context.max_frames == 7);
    CHECK(cl.context.no_pace);
  }
  {
    VisionCommandLine cl;
    REQUIRE_FALSE(cl.parse({"tune", "--config", config.c_str()}));
    CHECK(cl.context.command == VisionCommand::tune);
    CHECK(cl.context.config_path == config);
  }
  {
    VisionCommandLine cl;
    REQUIRE_FALSE(cl.parse({"cameras"}));
    CHECK(cl.context.command == VisionCommand::cameras);
  }
}

TEST_CASE("swarm-vision exits with 2 on an unknown --log-level, before it reads the config") {
  VisionCommandLine cl;
  const std::string config = existing_file();  // not a vision config: the level is checked first
  REQUIRE_FALSE(cl.parse({"check", "--config", config.c_str(), "--log-level", "loud"}));
  CHECK(run_vision(cl.context) == kExitBadInput);
}

TEST_CASE("swarm-vision exits with 2 on an unknown subcommand or a --config that does not exist") {
  CHECK(VisionCommandLine().parse({"calibrate"}) == kExitBadInput);
  CHECK(VisionCommandLine().parse({"--config", "/nonexistent/vision.toml"}) == kExitBadInput);
}

TEST_CASE("swarm-calibrate intrinsics needs images or a camera, a COLSxROWS board and a positive square") {
  IntrinsicsArgs a;
  a.square_m = 0.03;
  a.images = {"photos/"};
  const auto ok = check_intrinsics_args(a);
  REQUIRE(ok);
  CHECK(*ok == cv::Size(9, 6));  // the default board

  IntrinsicsArgs none = a;
  none.images.clear();
  const auto no_views = check_intrinsics_args(none);
  REQUIRE_FALSE(no_views);
  CHECK(no_views.error().message == "intrinsics: give chessboard images or --camera N");
  none.camera = 0;
  CHECK(check_intrinsics_args(none));

  IntrinsicsArgs board = a;
  board.board = "9by6";
  const auto bad_board = check_intrinsics_args(board);
  REQUIRE_FALSE(bad_board);
  CHECK(bad_board.error().message.find("COLSxROWS") != std::string::npos);

  IntrinsicsArgs flat = a;
  flat.square_m = 0.0;
  const auto bad_square = check_intrinsics_args(flat);
  REQUIRE_FALSE(bad_square);
  CHECK(bad_square.error().message == "--square: the side of one square in metres, > 0");
}

TEST_CASE("swarm-calibrate floor needs --points or --aruco") {
  FloorArgs a;
  const auto neither = check_floor_args(a);
  REQUIRE_FALSE(neither);
  CHECK(neither.error().message == "floor: give --points or --aruco");
  a.aruco = "markers.toml";
  CHECK(check_floor_args(a));
}

// run_vision and run_calibrate register their program's logger, which a process can do once: one call
// of each in this file; the other exits are checked on the binaries in test_process.cpp.
TEST_CASE("swarm-calibrate intrinsics without images or --camera exits with 2") {
  CalibrateCommandLine cl;
  REQUIRE_FALSE(cl.parse({"--log-level", "warn", "intrinsics", "--square", "0.03", "--out", "camera.yml"}));
  CHECK(run_calibrate(cl.context) == kExitBadInput);
}

TEST_CASE("swarm-calibrate exits with 2 without a subcommand") {
  CHECK(CalibrateCommandLine().parse({"--log-level", "warn"}) == kExitBadInput);
}
