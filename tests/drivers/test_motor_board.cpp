// The three board maps of DESIGN §5: exact channel writes for a few speeds, polarity, zero, brake, stop.
// "Positive" is the stock JetBot software's positive value (Adafruit BACKWARD: IN1 low, IN2 high).
#include <cerrno>
#include <cmath>

#include "jetswarm/drivers/motor_board.hpp"
#include "rig.hpp"

using namespace jetswarm::drivers;
using fake::ChannelWrite;

namespace {

struct BoardRig {
  fake::Rig rig;
  std::unique_ptr<LinuxI2cBus> bus;
  MotorBoard board;

  BoardRig(BoardType type, MotorBoard::Options options = {})
      : rig(default_address(type)),
        bus(rig.open_bus()),
        board(*bus, type, default_address(type), options, rig.sleeper()) {
    REQUIRE(board.init(1600.0).ok());
    rig.devices().clear_transfers();
  }
  // The channel writes of one set_wheels(left, right) alone (the transfers before it are cleared).
  std::string writes_of(double left, double right) {
    rig.devices().clear_transfers();
    REQUIRE(board.set_wheels(left, right).ok());
    return fake::str(fake::channel_writes(rig.devices().writes(default_address(board.type()))));
  }
};

}  // namespace

TEST_CASE("adafruit: init leaves every channel off at 1526 Hz") {
  BoardRig r(BoardType::adafruit);
  CHECK(r.rig.pca->reg(0xFE) == 3);
  for (int ch = 0; ch < 16; ++ch) CHECK(r.rig.pca->duty(ch) == 0.0);
}

TEST_CASE("adafruit: +0.5 / -0.25 drive motor 1 (ch8, IN1 ch10, IN2 ch9) BACKWARD and motor 2 FORWARD") {
  BoardRig r(BoardType::adafruit);
  // Left, stock positive = Adafruit BACKWARD: PWM, IN1 low, IN2 high. Right negative = FORWARD: PWM, IN2 low, IN1 high.
  const std::vector<ChannelWrite> expected = {{8, 0, 2048},  {10, 0, 4096}, {9, 4096, 0},
                                              {13, 0, 1024}, {12, 0, 4096}, {11, 4096, 0}};
  CHECK(r.writes_of(0.5, -0.25) == fake::str(expected));
  CHECK(r.rig.pca->duty(8) == 0.5);
  CHECK(r.rig.pca->duty(13) == 0.25);
}

TEST_CASE("adafruit: full speed sets the PWM channel's full-on bit") {
  BoardRig r(BoardType::adafruit);
  const std::vector<ChannelWrite> expected = {{8, 4096, 0},  {10, 0, 4096}, {9, 4096, 0},
                                              {13, 4096, 0}, {11, 0, 4096}, {12, 4096, 0}};
  CHECK(r.writes_of(1.0, 1.0) == fake::str(expected));
}

TEST_CASE("adafruit: a duty beyond 1 is clamped to full on") {
  BoardRig r(BoardType::adafruit);
  REQUIRE(r.board.set_wheels(3.0, -7.0).ok());
  CHECK(r.rig.pca->duty(8) == 1.0);
  CHECK(r.rig.pca->duty(11) == 1.0);  // right IN1 high: FORWARD
  CHECK(r.rig.pca->duty(12) == 0.0);
}

TEST_CASE("adafruit: exact zero after motion releases the wheel: PWM full off, IN1 low, IN2 low") {
  BoardRig r(BoardType::adafruit);
  REQUIRE(r.board.set_wheels(0.5, 0.5).ok());
  const std::vector<ChannelWrite> expected = {{8, 0, 4096}, {10, 0, 4096}, {9, 0, 4096}};
  CHECK(r.writes_of(0.0, 0.5) == fake::str(expected));  // the unchanged right wheel is not rewritten
}

TEST_CASE("adafruit: brake mode puts both inputs high at zero (TB6612 short brake)") {
  BoardRig r(BoardType::adafruit, {Polarity::stock, Polarity::stock, ZeroMode::brake});
  const std::vector<ChannelWrite> expected = {{8, 0, 4096},  {10, 4096, 0}, {9, 4096, 0},
                                              {13, 0, 4096}, {11, 4096, 0}, {12, 4096, 0}};
  CHECK(r.writes_of(0.0, 0.0) == fake::str(expected));
}

TEST_CASE("a reversed wheel turns the other way for the same command, the other wheel is unchanged") {
  BoardRig r(BoardType::adafruit, {Polarity::reversed, Polarity::stock, ZeroMode::coast});
  const std::vector<ChannelWrite> expected = {{8, 0, 2048},  {9, 0, 4096},  {10, 4096, 0},
                                              {13, 0, 2048}, {11, 0, 4096}, {12, 4096, 0}};
  CHECK(r.writes_of(0.5, 0.5) == fake::str(expected));
}

TEST_CASE("waveshare: positive PWMs ch1 (ch0 low) and ch2 (ch3 low), negative PWMs ch0 and ch3") {
  BoardRig r(BoardType::waveshare);
  CHECK(r.writes_of(0.5, 0.75) == fake::str({{0, 0, 4096}, {1, 0, 2048}, {3, 0, 4096}, {2, 0, 3072}}));
  CHECK(r.writes_of(-0.5, -0.25) == fake::str({{1, 0, 4096}, {0, 0, 2048}, {2, 0, 4096}, {3, 0, 1024}}));
  CHECK(r.writes_of(0.0, 0.0) == fake::str({{0, 0, 4096}, {1, 0, 4096}, {3, 0, 4096}, {2, 0, 4096}}));
}

TEST_CASE("waveshare-hat at 0x40: PWMA ch0 AIN1 ch1 AIN2 ch2, PWMB ch5 BIN1 ch3 BIN2 ch4") {
  BoardRig r(BoardType::waveshare_hat);
  CHECK(default_address(BoardType::waveshare_hat) == 0x40);
  const std::vector<ChannelWrite> expected = {{0, 0, 2048}, {1, 0, 4096}, {2, 4096, 0},
                                              {5, 0, 1024}, {4, 0, 4096}, {3, 4096, 0}};
  CHECK(r.writes_of(0.5, -0.25) == fake::str(expected));
}

TEST_CASE("stop turns every channel off through ALL_LED, whatever was running") {
  BoardRig r(BoardType::adafruit);
  REQUIRE(r.board.set_wheels(0.5, -0.5).ok());
  r.rig.devices().clear_transfers();
  REQUIRE(r.board.stop().ok());
  const std::vector<fake::RegWrite> expected = {{0xFA, 0x00}, {0xFB, 0x00}, {0xFC, 0x00}, {0xFD, 0x10}};
  CHECK(fake::str(r.rig.devices().writes(0x60)) == fake::str(expected));
  for (int ch = 0; ch < 16; ++ch) CHECK(r.rig.pca->duty(ch) == 0.0);
  r.rig.devices().clear_transfers();
  REQUIRE(r.board.stop().ok());  // always written, never skipped as "unchanged"
  CHECK(r.rig.devices().writes(0x60).size() == 4);
}

TEST_CASE("an unchanged command is not rewritten") {
  BoardRig r(BoardType::adafruit);
  REQUIRE(r.board.set_wheels(0.3, 0.3).ok());
  r.rig.devices().clear_transfers();
  REQUIRE(r.board.set_wheels(0.3, 0.3).ok());
  CHECK(r.rig.devices().transfers().empty());
}

TEST_CASE("a non-finite duty stops every channel and is reported") {
  BoardRig r(BoardType::adafruit);
  REQUIRE(r.board.set_wheels(0.5, 0.5).ok());
  auto res = r.board.set_wheels(0.5, std::nan(""));
  REQUIRE_FALSE(res.ok());
  CHECK(res.error().code == EINVAL);
  CHECK(res.error().message.find("right") != std::string::npos);
  for (int ch = 0; ch < 16; ++ch) CHECK(r.rig.pca->duty(ch) == 0.0);
}

TEST_CASE("an I2C failure names the bus and address, and the failed wheel is rewritten on the next command") {
  BoardRig r(BoardType::adafruit);
  r.rig.devices().fail_next(100, EREMOTEIO);
  auto res = r.board.set_wheels(0.5, 0.5);
  REQUIRE_FALSE(res.ok());
  CHECK(res.error().message.find("i2c bus 1 (/dev/i2c-1), address 0x60") != std::string::npos);
  CHECK(r.rig.devices().transfers().size() == 4);  // one write, 1 + 3 attempts, then it gave up
  r.rig.devices().fail_next(0, 0);
  r.rig.devices().clear_transfers();
  REQUIRE(r.board.set_wheels(0.5, 0.5).ok());
  CHECK(r.rig.devices().writes(0x60).size() == 24);
}

TEST_CASE("board names parse both ways") {
  for (auto t : {BoardType::adafruit, BoardType::waveshare, BoardType::waveshare_hat}) {
    CHECK(parse_board_type(board_name(t)) == t);
  }
  CHECK_FALSE(parse_board_type("sim").has_value());
  CHECK(default_address(BoardType::adafruit) == 0x60);
  CHECK(default_address(BoardType::waveshare) == 0x60);
}
