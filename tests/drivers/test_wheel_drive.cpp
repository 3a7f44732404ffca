// Wheel calibration (m/s -> duty) and the calibrated board the control loop drives.
#include <cmath>
#include <limits>

#include "jetswarm/drivers/wheel_drive.hpp"
#include "rig.hpp"

using namespace jetswarm::drivers;

namespace {
WheelCalibration cal() {
  WheelCalibration c;
  c.gain_mps_per_duty = 0.5;
  c.dead_band_duty = 0.1;
  c.max_duty = 0.9;
  c.trim = 0.0;
  c.stop_below_mps = 0.01;
  return c;
}
}  // namespace

TEST_CASE("zero speed is exact zero duty") { CHECK(duty_for_speed(0.0, cal()) == 0.0); }

TEST_CASE("speeds below stop_below_mps are exact zero, not a duty that only makes the motor whine") {
  CHECK(duty_for_speed(0.009, cal()) == 0.0);
  CHECK(duty_for_speed(-0.009, cal()) == 0.0);
  CHECK(duty_for_speed(1e-9, cal()) == 0.0);
}

TEST_CASE("above the threshold the dead band is added, so the wheel turns at the requested speed") {
  // duty = 0.1 + 0.2 / 0.5 = 0.5; exact in binary to 1e-12.
  CHECK(duty_for_speed(0.2, cal()) == doctest::Approx(0.5).epsilon(1e-12));
  CHECK(duty_for_speed(-0.2, cal()) == doctest::Approx(-0.5).epsilon(1e-12));
  CHECK(duty_for_speed(0.01, cal()) == doctest::Approx(0.12).epsilon(1e-12));
}

TEST_CASE("the duty saturates at max_duty, keeping the sign") {
  CHECK(duty_for_speed(10.0, cal()) == 0.9);
  CHECK(duty_for_speed(-10.0, cal()) == -0.9);
  CHECK(max_speed_mps(cal()) == doctest::Approx(0.4).epsilon(1e-12));  // 0.5 (0.9 - 0.1)
}

TEST_CASE("trim scales this wheel's duty above the dead band") {
  auto c = cal();
  c.trim = 0.1;
  CHECK(duty_for_speed(0.2, c) == doctest::Approx(0.1 + 1.1 * 0.4).epsilon(1e-12));
  CHECK(max_speed_mps(c) == doctest::Approx(0.4 / 1.1).epsilon(1e-12));
}

TEST_CASE("a non-finite speed is exact zero") {
  CHECK(duty_for_speed(std::nan(""), cal()) == 0.0);
  CHECK(duty_for_speed(std::numeric_limits<double>::infinity(), cal()) == 0.0);
}

TEST_CASE("a calibration that cannot work is named") {
  auto c = cal();
  CHECK(check_calibration(c).ok());
  c.dead_band_duty = 0.95;
  CHECK(check_calibration(c).error().message.find("dead_band_duty") != std::string::npos);
  c = cal();
  c.gain_mps_per_duty = 0.0;
  CHECK(check_calibration(c).error().message.find("gain_mps_per_duty") != std::string::npos);
  c = cal();
  c.max_duty = 1.5;
  CHECK(check_calibration(c).error().message.find("max_duty") != std::string::npos);
}

TEST_CASE("the calibrated board writes the calibrated duty on each wheel") {
  fake::Rig rig;
  auto bus = rig.open_bus();
  MotorBoard board(*bus, BoardType::adafruit, 0x60, {}, rig.sleeper());
  REQUIRE(board.init().ok());
  auto right = cal();
  right.gain_mps_per_duty = 0.4;
  CalibratedMotorBoard drive(board, cal(), right);
  REQUIRE(drive.set_wheel_speeds(0.2, 0.2).ok());
  CHECK(rig.pca->duty(8) == doctest::Approx(0.5).epsilon(1.0 / 4096));         // 0.1 + 0.2 / 0.5
  CHECK(rig.pca->duty(13) == doctest::Approx(0.6).epsilon(1.0 / 4096));        // 0.1 + 0.2 / 0.4
  CHECK(drive.max_wheel_speed_mps() == doctest::Approx(0.32).epsilon(1e-12));  // 0.4 (0.9 - 0.1)
  REQUIRE(drive.set_wheel_speeds(0.001, -0.001).ok());
  for (int ch = 8; ch <= 13; ++ch) CHECK(rig.pca->duty(ch) == 0.0);
  REQUIRE(drive.set_wheel_speeds(0.2, 0.2).ok());
  REQUIRE(drive.stop().ok());
  for (int ch = 0; ch < 16; ++ch) CHECK(rig.pca->duty(ch) == 0.0);
}
