#include <doctest/doctest.h>

#include <cmath>
#include <limits>

#include "jetswarm/control/wheels.hpp"

using namespace jetswarm;
using namespace jetswarm::control;

TEST_CASE("wheel mapping: V_L = v - w r, V_R = v + w r below the limit") {
  const WheelCommand w = to_wheels({0.2, 1.0}, 0.06, 0.5);
  CHECK(w.left_mps == doctest::Approx(0.14));
  CHECK(w.right_mps == doctest::Approx(0.26));
  CHECK_FALSE(w.saturated);
  CHECK(w.applied.v_mps == doctest::Approx(0.2));
  CHECK(w.applied.w_radps == doctest::Approx(1.0));
}

TEST_CASE("saturation scales both wheels and keeps the curvature") {
  const WheelCommand w = to_wheels({0.6, 4.0}, 0.06, 0.5);  // right wheel would be 0.84 m/s
  CHECK(w.saturated);
  CHECK(std::max(std::abs(w.left_mps), std::abs(w.right_mps)) == doctest::Approx(0.5));
  CHECK(w.applied.w_radps / w.applied.v_mps == doctest::Approx(4.0 / 0.6));
}

TEST_CASE("non-finite commands stop the wheels") {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const WheelCommand w = to_wheels({nan, 1.0}, 0.06, 0.5);
  CHECK(w.left_mps == 0.0);
  CHECK(w.right_mps == 0.0);
}
