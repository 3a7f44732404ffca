// `swarm-fw motor stop` (fw::motor_stop) down to the system calls: whatever is wrong with the config, it
// writes ALL_LED full off to the PCA9685s through the real LinuxI2cBus, then reports the problem (exit 2).
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "jetswarm/drivers/pca9685.hpp"
#include "jetswarm/fw/bench.hpp"
#include "rig.hpp"

using namespace jetswarm;

namespace {

const std::vector<fake::RegWrite> kAllOff = {{0xFA, 0x00}, {0xFB, 0x00}, {0xFC, 0x00}, {0xFD, 0x10}};

// Both JetBot boards' PCA9685s (adafruit/waveshare 0x60, waveshare-hat 0x40) on /dev/i2c-<bus>, each with
// a wheel running, as a crashed swarm-fw leaves them.
struct TwoBoards {
  std::shared_ptr<drivers::EmulatedPca9685> at60 = std::make_shared<drivers::EmulatedPca9685>();
  std::shared_ptr<drivers::EmulatedPca9685> at40 = std::make_shared<drivers::EmulatedPca9685>();
  explicit TwoBoards(int bus_number = 1) {
    auto& d = fake::I2cDevices::instance();
    d.reset();
    d.add_bus(bus_number);
    d.attach(bus_number, 0x60, at60);
    d.attach(bus_number, 0x40, at40);
    auto bus = drivers::LinuxI2cBus::open(bus_number, {});
    REQUIRE(bus.ok());
    REQUIRE(drivers::Pca9685(*bus.value(), 0x60).set_duty(8, 0.5).ok());
    REQUIRE(drivers::Pca9685(*bus.value(), 0x40).set_duty(0, 0.5).ok());
    REQUIRE(at60->duty(8) == 0.5);
    d.clear_transfers();
  }
  bool all_off() const {
    for (int ch = 0; ch < 16; ++ch)
      if (at60->duty(ch) != 0.0 || at40->duty(ch) != 0.0) return false;
    return true;
  }
};

struct TempConfig {
  std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("jetswarm-stop-" + std::to_string(::getpid()) + ".toml");
  explicit TempConfig(const std::string& text) { std::ofstream(path) << text; }
  ~TempConfig() { std::filesystem::remove(path); }
};

// fw::motor_stop with a config file holding `config_text` (and `--board` when given): its exit code.
int motor_stop_with_config(const std::string& config_text, const std::string& board = "") {
  TempConfig cfg(config_text);
  fw::GlobalOptions o;
  o.config_path = cfg.path.string();
  if (!board.empty()) o.board = board;
  return fw::motor_stop(o);
}

}  // namespace

TEST_CASE("motor stop with a TOML error in the config still writes full off to both JetBot boards, exit 2") {
  TwoBoards boards;
  // A syntax error in another table.
  CHECK(motor_stop_with_config("[robot]\nid = 1\n[control\nrate_hz = 50\n") == jetswarm::kExitBadInput);
  CHECK(boards.all_off());
  CHECK(fake::I2cDevices::instance().writes(0x60) == kAllOff);
  CHECK(fake::I2cDevices::instance().writes(0x40) == kAllOff);
}

TEST_CASE("motor stop with an unknown [board] key stops on the bus the file names, exit 2") {
  TwoBoards boards(7);
  CHECK(motor_stop_with_config("[board]\ntype = \"waveshare\"\nbus = 7\nfrequency = 1600\n") ==
        jetswarm::kExitBadInput);
  CHECK(boards.all_off());
  CHECK(fake::I2cDevices::instance().writes(0x60) == kAllOff);
}

TEST_CASE("motor stop with no config file to read stops both JetBot boards, exit 2") {
  const struct {
    const char* given;
    const char* config_path;  // --config ("": none)
    const char* board;        // --board ("": none)
  } cases[] = {
      {"a config file that is not there", "/nonexistent/jetswarm/robot.toml", ""},
      {"no config file and an unknown --board", "", "jetbot"},
  };
  for (const auto& c : cases) {
    CAPTURE(c.given);
    TwoBoards boards;
    fw::GlobalOptions o;
    o.config_path = c.config_path;
    o.board = c.board;
    CHECK(fw::motor_stop(o) == jetswarm::kExitBadInput);
    CHECK(boards.all_off());
  }
}

TEST_CASE("motor stop with a bad config and --board stops only that board's chip") {
  TwoBoards boards;
  CHECK(motor_stop_with_config("[board]\ntype = \"jetbot\"\n", "waveshare-hat") == jetswarm::kExitBadInput);
  CHECK(fake::I2cDevices::instance().writes(0x40) == kAllOff);
  CHECK(fake::I2cDevices::instance().writes(0x60).empty());
  CHECK(boards.at40->duty(0) == 0.0);
}

TEST_CASE("motor stop with a good config writes ALL_LED off to its board only, exit 0") {
  TwoBoards boards;
  CHECK(motor_stop_with_config("[board]\ntype = \"adafruit\"\n") == jetswarm::kExitOk);
  CHECK(fake::I2cDevices::instance().writes(0x60) == kAllOff);
  CHECK(fake::I2cDevices::instance().writes(0x40).empty());
}
