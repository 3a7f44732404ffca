#include <doctest/doctest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "jetswarm/calibration/calibration_file.hpp"
#include "jetswarm/config.hpp"
#include "jetswarm/fw/calibrate.hpp"

namespace cal = jetswarm::calibration;

TEST_CASE("swarm-fw run takes the calibration file when there is one and refuses a bad one") {
  const auto dir = std::filesystem::temp_directory_path() / ("jetswarm-calrun-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "calibration.toml").string();
  CHECK_FALSE(jetswarm::fw::load_run_calibration("", path).has_value());             // none: the config's values stay
  CHECK_THROWS_AS(jetswarm::fw::load_run_calibration(path), jetswarm::ConfigError);  // named but missing
  cal::Fit fit;
  fit.left = {0.61, 0.1, 0.54, 1.0};
  fit.right = {0.41, 0.15, 0.35, 0.9};
  fit.half_separation_m = 0.066;
  REQUIRE(cal::write_calibration_file(path, cal::calibration_toml(fit, "test")) == "");
  const auto file = jetswarm::fw::load_run_calibration("", path);
  REQUIRE(file.has_value());
  jetswarm::fw::RunConfig cfg;
  cfg.board.right.trim = 0.05;
  jetswarm::fw::apply_calibration(*file, cfg);
  CHECK(cfg.board.left.gain_mps_per_duty == doctest::Approx(0.61));
  CHECK(cfg.board.right.dead_band_duty == doctest::Approx(0.15));
  CHECK(cfg.board.right.max_duty == doctest::Approx(0.9));
  CHECK(cfg.board.right.trim == 0.0);
  CHECK(cfg.app.control.robot.half_separation_m == doctest::Approx(0.066));
  {
    std::ofstream(path) << "version = 1\nhalf_separation_m = 0.06\n[left]\ngain_mps_per_duty = 0.5\n"
                           "dead_band_duty = 0.95\n[right]\ngain_mps_per_duty = 0.5\ndead_band_duty = 0.1\n";
  }
  try {
    (void)jetswarm::fw::load_run_calibration("", path);
    FAIL("a bad calibration file was accepted");
  } catch (const jetswarm::ConfigError& e) {
    CHECK(std::string(e.what()).find("left.dead_band_duty") != std::string::npos);
    CHECK(std::string(e.what()).find(path) != std::string::npos);
  }
  std::filesystem::remove_all(dir);
}
