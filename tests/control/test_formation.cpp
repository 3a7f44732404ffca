#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <random>

#include "jetswarm/control/formation.hpp"

using namespace jetswarm;
using namespace jetswarm::control;

namespace {
constexpr double kD = 0.05;

// psi difference across a small step, unwrapped.
double dpsi(double a, double b) { return wrap_angle(b - a); }
}  // namespace

TEST_CASE("l-psi kinematics match numerical derivatives of the l and psi definitions") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 200; ++trial) {
    const Pose2 li{u(rng), u(rng), 3.0 * u(rng)};
    const Pose2 fj{u(rng), u(rng), 3.0 * u(rng)};
    const Twist ui{0.3 * u(rng), 2.0 * u(rng)};
    const Twist uj{0.3 * u(rng), 2.0 * u(rng)};
    const LPsiMeasure m0 = measure_lpsi(li, fj, kD);
    if (m0.l_m < 0.1) continue;  // psi is ill-conditioned close to the leader
    const double h = 1e-6;
    const LPsiMeasure m1 = measure_lpsi(integrate_unicycle(li, ui, h), integrate_unicycle(fj, uj, h), kD);
    const LPsiRates r = lpsi_kinematics(li, ui, fj, uj, kD);
    // Central differences are not available through exact integration; forward difference error is O(h).
    CHECK(r.l_dot_mps == doctest::Approx((m1.l_m - m0.l_m) / h).epsilon(1e-4));
    CHECK(r.psi_dot_radps == doctest::Approx(dpsi(m0.psi_rad, m1.psi_rad) / h).epsilon(1e-4));
  }
}

TEST_CASE("l-psi law gives l_dot = p_l and psi_dot = p_psi exactly (leader and world bearings)") {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 100; ++trial) {
    const LeaderState li{{u(rng), u(rng), 3.0 * u(rng)}, {0.2 * u(rng), u(rng)}};
    const Pose2 fj{u(rng) + 1.5, u(rng), 3.0 * u(rng)};
    const double p_l = 0.1 * u(rng);
    const double p_psi = 0.5 * u(rng);
    const Twist uj = lpsi_law(li, fj, kD, p_l, p_psi, BearingFrame::Leader, 0.02);
    const LPsiRates r = lpsi_kinematics(li.pose, li.twist, fj, uj, kD);
    CHECK(r.l_dot_mps == doctest::Approx(p_l).epsilon(1e-9));
    CHECK(r.psi_dot_radps == doctest::Approx(p_psi).epsilon(1e-9));
    // World frame: phi = theta_i + psi, so phi_dot = psi_dot + w_i.
    const Twist uw = lpsi_law(li, fj, kD, p_l, p_psi, BearingFrame::World, 0.02);
    const LPsiRates rw = lpsi_kinematics(li.pose, li.twist, fj, uw, kD);
    CHECK(rw.psi_dot_radps + li.twist.w_radps == doctest::Approx(p_psi).epsilon(1e-9));
  }
}

TEST_CASE("l-ll law gives both separation rates exactly away from the singularity") {
  const LeaderState li{{0.0, 0.0, 0.3}, {0.1, 0.2}};
  const LeaderState lj{{-0.2, -0.25, 0.1}, {0.08, -0.1}};
  const Pose2 fk{-0.35, 0.05, 0.5};
  const auto r = ll_law(li, lj, fk, kD, 0.03, -0.02, 0.01);
  REQUIRE(r.has_value());
  const LPsiRates ri = lpsi_kinematics(li.pose, li.twist, fk, r->twist, kD);
  const LPsiRates rj = lpsi_kinematics(lj.pose, lj.twist, fk, r->twist, kD);
  CHECK(ri.l_dot_mps == doctest::Approx(0.03).epsilon(1e-9));
  CHECK(rj.l_dot_mps == doctest::Approx(-0.02).epsilon(1e-9));
}

TEST_CASE("l-l refuses to divide when the leaders and P_k are collinear") {
  const LeaderState li{{0.0, 0.0, 0.0}, {0.1, 0.0}};
  const LeaderState lj{{-0.3, 0.0, 0.0}, {0.1, 0.0}};
  const Pose2 fk{-0.65, 0.0, 0.0};  // P_k on the line through both leaders: S = 0
  CHECK(std::abs(ll_s(li.pose, lj.pose, fk, kD)) < 1e-12);
  CHECK_FALSE(ll_law(li, lj, fk, kD, 0.01, 0.01, 0.05).has_value());
}

TEST_CASE("follower controller hands a collinear l-l follower to l-psi and commands finite wheels") {
  FollowerSpec spec{3, LLSpec{1, 2, 0.3, 0.3, -1}};
  FollowerController c(spec, FormationGains{}, kD);
  const std::array<LeaderState, 2> leaders{LeaderState{{0.0, 0.0, 0.0}, {0.05, 0.0}},
                                           LeaderState{{-0.3, 0.0, 0.0}, {0.05, 0.0}}};
  const auto out = c.update({-0.65, 0.0, 0.0}, leaders, 0.02);
  CHECK(out.fallback);
  CHECK(std::isfinite(out.twist.v_mps));
  CHECK(std::isfinite(out.twist.w_radps));
  CHECK(std::abs(out.twist.w_radps) < 20.0);
}

TEST_CASE("l-psi with the follower's point on the leader's axle centre (l = 0) stays finite") {
  const LeaderState li{{0.0, 0.0, 0.0}, {0.1, 0.3}};
  const Pose2 fj{-kD, 0.0, 0.0};  // P_j == p_i
  const Twist u = lpsi_law(li, fj, kD, 0.05, 0.1, BearingFrame::Leader, 0.02);
  CHECK(std::isfinite(u.v_mps));
  CHECK(std::isfinite(u.w_radps));
}

TEST_CASE("l-l target point lies on the spec's side: the mirror image is an error") {
  FollowerSpec right{3, LLSpec{1, 2, 0.3, 0.3, -1}};
  FollowerSpec left{3, LLSpec{1, 2, 0.3, 0.3, +1}};
  const std::array<Pose2, 2> leaders{Pose2{0, 0, 0}, Pose2{-0.3, 0, 0}};
  const Vec2 tr = target_point(right, leaders);
  const Vec2 tl = target_point(left, leaders);
  CHECK(tr.x() == doctest::Approx(-0.15));
  CHECK(tl.x() == doctest::Approx(-0.15));
  CHECK(tl.y() == doctest::Approx(-tr.y()));
  // Line 1 -> 2 points along -x, so its left is -y.
  CHECK(tl.y() < 0.0);
}

TEST_CASE("triangle preset is the paper's [l12, psi12, l13, l23] = [l, 1.3 pi, l, l]") {
  const std::array<int, 3> ids{1, 2, 3};
  const auto f = formation_preset("triangle", ids, 0.3, kD);
  REQUIRE(f.ok());
  REQUIRE(f->followers.size() == 2);
  const auto& lp = std::get<LPsiSpec>(f->followers[0].law);
  CHECK(lp.l_m == doctest::Approx(0.3));
  CHECK(wrap_angle(lp.psi_rad - 1.3 * kPi) == doctest::Approx(0.0));
  const auto& ll = std::get<LLSpec>(f->followers[1].law);
  CHECK(ll.l_ik_m == doctest::Approx(0.3));
  CHECK(ll.l_jk_m == doctest::Approx(0.3));
  CHECK(validate(*f, ids).ok());
}

TEST_CASE("shape offsets convert to specs whose target points reproduce the offsets") {
  // Given a wedge of offsets for P_j in the leader frame, with robot 4 l-l on robots 2 and 3
  const double d = kD;
  const std::vector<ShapeSlot> slots{{2, {-0.3, 0.2}, {}}, {3, {-0.3, -0.2}, {}}, {4, {-0.6, 0.0}, {2, 3}}};
  const Formation f = formation_from_shape(1, slots, d);
  const Pose2 leader{1.0, 2.0, 0.7};
  auto to_world = [&](const Vec2& off) -> Vec2 {
    return leader.position() + Eigen::Rotation2Dd(leader.heading_rad) * off;
  };
  // When every robot sits at its target with the leader's heading
  std::map<int, Pose2> poses{{1, leader}};
  for (const auto& s : slots) {
    const Vec2 p = to_world(s.offset_m - Vec2(d, 0.0));
    poses[s.id] = {p.x(), p.y(), leader.heading_rad};
  }
  // Then each spec's target point is the offset point P_j: zero formation error
  for (const auto& spec : f.followers) {
    std::vector<Pose2> lp;
    for (int l : spec.leaders()) lp.push_back(poses[l]);
    const Vec2 target = target_point(spec, lp);
    CHECK((target - poses[spec.id].offset_point(d)).norm() < 1e-9);
  }
}

TEST_CASE("validate names the follower and the fault") {
  const std::array<int, 3> ids{1, 2, 3};
  Formation f;
  f.leader_id = 1;
  f.followers.push_back({2, LPsiSpec{7, 0.3, 0.0, BearingFrame::Leader}});
  CHECK(validate(f, ids).error().message.find("unknown robot 7") != std::string::npos);
  f.followers[0] = {2, LPsiSpec{3, 0.3, 0.0, BearingFrame::Leader}};
  f.followers.push_back({3, LPsiSpec{2, 0.3, 0.0, BearingFrame::Leader}});
  CHECK(validate(f, ids).error().message.find("not placed before") != std::string::npos);
}

TEST_CASE("unknown preset lists the known ones") {
  const std::array<int, 3> ids{1, 2, 3};
  const auto f = formation_preset("hexagon", ids, 0.3, kD);
  REQUIRE_FALSE(f.ok());
  CHECK(f.error().message.find("wedge") != std::string::npos);
}

TEST_CASE("every preset beyond the paper's three robots references the leader itself (no chain)") {
  // A chain amplifies noise down its length (issue 14: a 30-robot column chained robot to robot lost
  // its shape, 1.3 m RMS); a star keeps every follower one hop from the leader at any N.
  for (const char* name : {"abreast", "column", "wedge", "grid", "circle"}) {
    for (const int n : {2, 3, 10, 30, 100}) {
      std::vector<int> ids;
      for (int i = 1; i <= n; ++i) ids.push_back(i);
      const auto f = formation_preset(name, ids, 0.3, 0.05);
      REQUIRE_MESSAGE(f, name);
      CHECK(f->followers.size() == static_cast<std::size_t>(n - 1));
      for (const auto& spec : f->followers) CHECK(spec.leaders() == std::vector<int>{1});
    }
  }
}

TEST_CASE("grid and circle presets keep every pair of set points at least the spacing apart") {
  for (const char* name : {"grid", "circle"}) {
    for (const int n : {3, 4, 7, 10, 30, 50, 100}) {
      std::vector<int> ids;
      for (int i = 1; i <= n; ++i) ids.push_back(i);
      const auto f = formation_preset(name, ids, 0.3, 0.05);
      REQUIRE(f);
      const auto shape = formation_shape(*f, 0.05);
      REQUIRE(shape.size() == static_cast<std::size_t>(n));
      double nearest = 1e9;
      double farthest = 0.0;
      for (const auto& [a, pa] : shape) {
        farthest = std::max(farthest, pa.norm());
        for (const auto& [b, pb] : shape)
          if (a < b) nearest = std::min(nearest, (pa - pb).norm());
      }
      INFO(name << " n=" << n);
      // Followers sit d behind their lattice place, the leader on it: the leader's row-neighbours are
      // sqrt(s^2 + d^2) away, everything else at least s.
      CHECK(nearest >= 0.3 - 1e-9);
      if (std::string(name) == "grid") {
        // A near-square block: ceil(sqrt(n)) columns, so at most that many rows.
        const double side = std::ceil(std::sqrt(n)) * 0.3;
        CHECK(farthest <= std::hypot(side, side) + 1e-9);
      }
    }
  }
}

TEST_CASE("circle preset puts the leader at the front and closes the ring at equal chords") {
  std::vector<int> ids;
  for (int i = 1; i <= 12; ++i) ids.push_back(i);
  const auto f = formation_preset("circle", ids, 0.3, 0.05);
  REQUIRE(f);
  // The offset points lie on one circle behind the leader, of radius s / (2 sin(pi / n)).
  const double r = 0.3 / (2.0 * std::sin(kPi / 12.0));
  for (const auto& spec : f->followers) {
    const auto& lp = std::get<LPsiSpec>(spec.law);
    const Vec2 p = lp.l_m * unit(lp.psi_rad);
    CHECK((p - Vec2(-r, 0.0)).norm() == doctest::Approx(r).epsilon(1e-9));
    CHECK(p.x() < 0.0);
  }
}

namespace {
// The sum of squared distances from each robot to its set point when `ids` is the preset's order.
double squared_travel(const std::string& preset, const std::vector<int>& ids, const Pose2& leader,
                      const std::map<int, Vec2>& at) {
  const auto f = formation_preset(preset, ids, 0.3, kD);
  REQUIRE(f);
  const auto shape = formation_shape(*f, kD, leader);
  double sum = 0.0;
  for (const auto& [id, p] : at) sum += (p - shape.at(id)).squaredNorm();
  return sum;
}
}  // namespace

TEST_CASE("nearest slots: robots standing on a permuted preset's set points get exactly those slots back") {
  const std::vector<int> ids{1, 2, 3, 4, 5, 6, 7};
  const std::vector<int> permuted{1, 5, 7, 2, 6, 3, 4};
  const Pose2 leader{1.0, 2.0, 0.7};
  for (const char* preset : {"wedge", "abreast", "grid", "circle", "column"}) {
    CAPTURE(preset);
    const auto f = formation_preset(preset, permuted, 0.3, kD);
    REQUIRE(f);
    std::map<int, Vec2> at = formation_shape(*f, kD, leader);
    at.erase(1);
    const auto assigned = assign_preset_slots(preset, ids, 0.3, kD, leader, at);
    REQUIRE(assigned);
    CHECK(*assigned == permuted);
  }
}

TEST_CASE("nearest slots: the assignment's squared travel is the least of every order (brute force, 6 followers)") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.5, 1.5);
  const Pose2 leader{0.0, 0.0, 0.3};
  for (int trial = 0; trial < 20; ++trial) {
    std::map<int, Vec2> at;
    for (int id = 2; id <= 7; ++id) at[id] = {u(rng), u(rng)};
    std::vector<int> ids{1, 2, 3, 4, 5, 6, 7};
    const auto assigned = assign_preset_slots("wedge", ids, 0.3, kD, leader, at);
    REQUIRE(assigned);
    CHECK(assigned->front() == 1);
    const double got = squared_travel("wedge", *assigned, leader, at);
    double best = std::numeric_limits<double>::infinity();
    std::vector<int> followers(ids.begin() + 1, ids.end());
    do {
      std::vector<int> order{1};
      order.insert(order.end(), followers.begin(), followers.end());
      best = std::min(best, squared_travel("wedge", order, leader, at));
    } while (std::next_permutation(followers.begin(), followers.end()));
    CHECK(got == doctest::Approx(best).epsilon(1e-12));
  }
}

TEST_CASE("nearest slots: a robot with no position keeps its place, and a preset that does not apply is an error") {
  const std::vector<int> ids{1, 2, 3, 4};
  const Pose2 leader{};
  // 3 has no position: it keeps slot 2 of 3; 2 and 4 swap to the slots they stand on.
  const auto f = formation_preset("abreast", std::vector<int>{1, 4, 3, 2}, 0.3, kD);
  REQUIRE(f);
  const auto shape = formation_shape(*f, kD, leader);
  const auto assigned = assign_preset_slots("abreast", ids, 0.3, kD, leader, {{2, shape.at(2)}, {4, shape.at(4)}});
  REQUIRE(assigned);
  CHECK(*assigned == std::vector<int>{1, 4, 3, 2});
  CHECK_FALSE(assign_preset_slots("triangle", ids, 0.3, kD, leader, {}));
  CHECK_FALSE(assign_preset_slots("hexagon", ids, 0.3, kD, leader, {}));
}
