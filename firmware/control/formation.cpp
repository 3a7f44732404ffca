#include "jetswarm/control/formation.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <set>

namespace jetswarm::control {

std::vector<int> FollowerSpec::leaders() const {
  if (const auto* lp = std::get_if<LPsiSpec>(&law)) return {lp->leader};
  const auto& ll = std::get<LLSpec>(law);
  return {ll.leader_i, ll.leader_j};
}

const FollowerSpec* Formation::find(int id) const {
  for (const auto& f : followers)
    if (f.id == id) return &f;
  return nullptr;
}

LPsiMeasure measure_lpsi(const Pose2& leader, const Pose2& follower, double d_m) {
  const Vec2 rel = follower.offset_point(d_m) - leader.position();
  const double psi = wrap_angle(std::atan2(rel.y(), rel.x()) - leader.heading_rad);
  return {rel.norm(), psi, wrap_angle(leader.heading_rad - follower.heading_rad + psi)};
}

LPsiRates lpsi_kinematics(const Pose2& leader, const Twist& ui, const Pose2& follower, const Twist& uj, double d) {
  const LPsiMeasure m = measure_lpsi(leader, follower, d);
  const double l_dot =
      uj.v_mps * std::cos(m.gamma_rad) + d * uj.w_radps * std::sin(m.gamma_rad) - ui.v_mps * std::cos(m.psi_rad);
  const double psi_dot = (ui.v_mps * std::sin(m.psi_rad) - uj.v_mps * std::sin(m.gamma_rad) +
                          d * uj.w_radps * std::cos(m.gamma_rad) - m.l_m * ui.w_radps) /
                         m.l_m;
  return {l_dot, psi_dot};
}

Twist lpsi_law(const LeaderState& leader, const Pose2& follower, double d, double p_l, double p_psi, BearingFrame frame,
               double min_l_m) {
  const LPsiMeasure m = measure_lpsi(leader.pose, follower, d);
  const double l = std::max(m.l_m, min_l_m);
  const double vi = leader.twist.v_mps;
  const double r1 = p_l + vi * std::cos(m.psi_rad);
  double r2 = p_psi - vi * std::sin(m.psi_rad) / l;
  if (frame == BearingFrame::Leader) r2 += leader.twist.w_radps;
  const double cg = std::cos(m.gamma_rad);
  const double sg = std::sin(m.gamma_rad);
  return {cg * r1 - l * sg * r2, (sg * r1 + l * cg * r2) / d};
}

double ll_s(const Pose2& li, const Pose2& lj, const Pose2& follower, double d) {
  const LPsiMeasure mi = measure_lpsi(li, follower, d);
  const LPsiMeasure mj = measure_lpsi(lj, follower, d);
  return std::sin(mj.gamma_rad - mi.gamma_rad);
}

std::optional<LLResult> ll_law(const LeaderState& li, const LeaderState& lj, const Pose2& follower, double d,
                               double p_ik, double p_jk, double min_abs_s) {
  const LPsiMeasure mi = measure_lpsi(li.pose, follower, d);
  const LPsiMeasure mj = measure_lpsi(lj.pose, follower, d);
  const double s = std::sin(mj.gamma_rad - mi.gamma_rad);
  if (!(std::abs(s) >= min_abs_s) || std::abs(s) < 1e-6) return std::nullopt;
  const double sigma1 = p_ik + li.twist.v_mps * std::cos(mi.psi_rad);
  const double sigma2 = p_jk + lj.twist.v_mps * std::cos(mj.psi_rad);
  const double v = (std::sin(mj.gamma_rad) * sigma1 - std::sin(mi.gamma_rad) * sigma2) / s;
  const double w = (std::cos(mi.gamma_rad) * sigma2 - std::cos(mj.gamma_rad) * sigma1) / (d * s);
  return LLResult{{v, w}, s};
}

namespace {

// Intersection of circle(c_i, r_i) and circle(c_j, r_j) on `side` of the line c_i -> c_j. Where the
// circles do not meet, the point on the line between them that splits the error evenly.
Vec2 circle_intersection(const Vec2& ci, double ri, const Vec2& cj, double rj, int side) {
  const Vec2 dv = cj - ci;
  const double dist = dv.norm();
  if (dist < 1e-9) return ci + ri * Vec2(1.0, 0.0);
  const Vec2 u = dv / dist;
  const Vec2 n(-u.y(), u.x());  // left normal
  const double a = (ri * ri - rj * rj + dist * dist) / (2.0 * dist);
  const double h2 = ri * ri - a * a;
  const double h = h2 > 0.0 ? std::sqrt(h2) : 0.0;
  return ci + a * u + static_cast<double>(side) * h * n;
}

}  // namespace

Vec2 target_point(const FollowerSpec& spec, std::span<const Pose2> leaders) {
  if (const auto* lp = std::get_if<LPsiSpec>(&spec.law)) {
    const Pose2& li = leaders[0];
    const double bearing = lp->frame == BearingFrame::Leader ? li.heading_rad + lp->psi_rad : lp->psi_rad;
    return li.position() + lp->l_m * unit(bearing);
  }
  const auto& ll = std::get<LLSpec>(spec.law);
  return circle_intersection(leaders[0].position(), ll.l_ik_m, leaders[1].position(), ll.l_jk_m, ll.side);
}

FollowerController::FollowerController(FollowerSpec spec, FormationGains gains, double d_m)
    : spec_(std::move(spec)), gains_(gains), d_m_(d_m) {}

void FollowerController::reset() {
  int_a_ = 0.0;
  int_b_ = 0.0;
  fallback_ = false;
}

double FollowerController::integrate(double& state, double error, double ki, double limit, double dt_s,
                                     bool moving) const {
  if (moving) state = std::clamp(state + ki * error * dt_s, -limit, limit);
  return state;
}

FollowerController::Output FollowerController::update(const Pose2& self, std::span<const LeaderState> leaders,
                                                      double dt_s) {
  const FormationGains& g = gains_;
  Output out;
  if (const auto* lp = std::get_if<LPsiSpec>(&spec_.law)) {
    const LeaderState& li = leaders[0];
    const LPsiMeasure m = measure_lpsi(li.pose, self, d_m_);
    const double bearing = lp->frame == BearingFrame::Leader ? m.psi_rad : wrap_angle(li.pose.heading_rad + m.psi_rad);
    const double e_l = lp->l_m - m.l_m;
    const double e_psi = wrap_angle(lp->psi_rad - bearing);
    const bool moving = std::abs(li.twist.v_mps) > g.integrate_above_mps;
    const double p_l = g.k_l_per_s * e_l + integrate(int_a_, e_l, g.ki_l_per_s2, g.integral_limit_l_mps, dt_s, moving);
    const double p_psi =
        g.k_psi_per_s * e_psi + integrate(int_b_, e_psi, g.ki_psi_per_s2, g.integral_limit_psi_radps, dt_s, moving);
    out.twist = lpsi_law(li, self, d_m_, p_l, p_psi, lp->frame, g.min_l_m);
    const std::array<Pose2, 1> poses{li.pose};
    out.target_point = target_point(spec_, poses);
    return out;
  }

  const auto& ll = std::get<LLSpec>(spec_.law);
  const LeaderState& li = leaders[0];
  const LeaderState& lj = leaders[1];
  const std::array<Pose2, 2> poses{li.pose, lj.pose};
  out.target_point = target_point(spec_, poses);
  const double s = ll_s(li.pose, lj.pose, self, d_m_);
  out.s = s;
  // Hand over to l-psi on leader i when near-singular (|S| small) or on the mirror side (sign of S wrong).
  const double signed_s = s * static_cast<double>(ll.side);
  const bool want_fallback = fallback_ ? signed_s < g.ll_resume_above : signed_s < g.ll_switch_below;
  if (want_fallback != fallback_) {
    int_a_ = 0.0;
    int_b_ = 0.0;
    fallback_ = want_fallback;
  }
  const bool moving = std::abs(li.twist.v_mps) > g.integrate_above_mps;
  const LPsiMeasure mi = measure_lpsi(li.pose, self, d_m_);
  if (!fallback_) {
    const LPsiMeasure mj = measure_lpsi(lj.pose, self, d_m_);
    const double e_ik = ll.l_ik_m - mi.l_m;
    const double e_jk = ll.l_jk_m - mj.l_m;
    const double p_ik =
        g.k_l_per_s * e_ik + integrate(int_a_, e_ik, g.ki_l_per_s2, g.integral_limit_l_mps, dt_s, moving);
    const double p_jk =
        g.k_l_per_s * e_jk + integrate(int_b_, e_jk, g.ki_l_per_s2, g.integral_limit_l_mps, dt_s, moving);
    if (auto r = ll_law(li, lj, self, d_m_, p_ik, p_jk, 0.5 * g.ll_switch_below)) {
      out.twist = r->twist;
      return out;
    }
    fallback_ = true;  // cannot happen with the hysteresis above, but never divide by a tiny S
  }
  out.fallback = true;
  const Vec2 rel = out.target_point - li.pose.position();
  const double l_target = rel.norm();
  const double psi_target = wrap_angle(std::atan2(rel.y(), rel.x()) - li.pose.heading_rad);
  const double e_l = l_target - mi.l_m;
  const double e_psi = wrap_angle(psi_target - mi.psi_rad);
  out.twist = lpsi_law(li, self, d_m_, g.k_l_per_s * e_l, g.k_psi_per_s * e_psi, BearingFrame::Leader, g.min_l_m);
  return out;
}

Result<> validate(const Formation& f, std::span<const int> robot_ids) {
  auto known = [&](int id) { return std::find(robot_ids.begin(), robot_ids.end(), id) != robot_ids.end(); };
  if (!known(f.leader_id))
    return Result<>::failure("leader " + std::to_string(f.leader_id) + " is not a robot of the scenario");
  std::set<int> placed{f.leader_id};
  for (const auto& fs : f.followers) {
    const std::string who = "follower " + std::to_string(fs.id);
    if (!known(fs.id)) return Result<>::failure(who + " is not a robot of the scenario");
    if (placed.count(fs.id) != 0U) return Result<>::failure(who + " is listed twice or is the leader");
    for (int l : fs.leaders()) {
      if (!known(l)) return Result<>::failure(who + " follows unknown robot " + std::to_string(l));
      if (l == fs.id) return Result<>::failure(who + " follows itself");
      if (placed.count(l) == 0U)
        return Result<>::failure(who + " follows robot " + std::to_string(l) +
                                 ", which is not placed before it (cycle or wrong order)");
    }
    if (const auto* lp = std::get_if<LPsiSpec>(&fs.law)) {
      if (!(lp->l_m > 0.0) || !std::isfinite(lp->l_m)) return Result<>::failure(who + ": l must be > 0");
      if (!std::isfinite(lp->psi_rad)) return Result<>::failure(who + ": psi must be finite");
    } else {
      const auto& ll = std::get<LLSpec>(fs.law);
      if (ll.leader_i == ll.leader_j) return Result<>::failure(who + ": l-l needs two different leaders");
      if (!(ll.l_ik_m > 0.0) || !(ll.l_jk_m > 0.0) || !std::isfinite(ll.l_ik_m) || !std::isfinite(ll.l_jk_m))
        return Result<>::failure(who + ": l-l distances must be > 0");
      if (ll.side != 1 && ll.side != -1) return Result<>::failure(who + ": l-l side must be +1 or -1");
    }
    placed.insert(fs.id);
  }
  return {};
}

Formation formation_from_shape(int leader_id, std::span<const ShapeSlot> slots, double d_m) {
  Formation f;
  f.leader_id = leader_id;
  // Axle centre of each placed robot in the leader frame, assuming headings aligned with the leader.
  auto axle = [&](int id) -> Vec2 {
    if (id == leader_id) return Vec2::Zero();
    for (const auto& s : slots)
      if (s.id == id) return s.offset_m - Vec2(d_m, 0.0);
    return Vec2::Zero();
  };
  for (const auto& slot : slots) {
    FollowerSpec spec;
    spec.id = slot.id;
    if (slot.leaders.size() == 2) {
      const Vec2 pi = axle(slot.leaders[0]);
      const Vec2 pj = axle(slot.leaders[1]);
      spec.law = LLSpec{slot.leaders[0], slot.leaders[1], (slot.offset_m - pi).norm(), (slot.offset_m - pj).norm(),
                        cross(pj - pi, slot.offset_m - pi) >= 0.0 ? 1 : -1};
    } else {
      const int leader = slot.leaders.empty() ? leader_id : slot.leaders[0];
      const Vec2 rel = slot.offset_m - axle(leader);
      spec.law = LPsiSpec{leader, rel.norm(), std::atan2(rel.y(), rel.x()), BearingFrame::Leader};
    }
    f.followers.push_back(spec);
  }
  return f;
}

std::map<int, Vec2> formation_shape(const Formation& f, double d_m) { return formation_shape(f, d_m, Pose2{}); }

std::map<int, Vec2> formation_shape(const Formation& f, double d_m, const Pose2& leader) {
  // Place every robot at its target, all headed as the leader.
  const Vec2 back = d_m * unit(leader.heading_rad);
  std::map<int, Vec2> axle{{f.leader_id, leader.position()}};
  for (const auto& spec : f.followers) {
    std::vector<Pose2> leaders;
    for (int l : spec.leaders()) {
      const auto it = axle.find(l);
      if (it == axle.end()) return axle;  // invalid order: validate() reports it
      leaders.push_back({it->second.x(), it->second.y(), leader.heading_rad});
    }
    axle[spec.id] = target_point(spec, leaders) - back;
  }
  return axle;
}

Footprint formation_footprint(const Formation& f, double d_m, double body_radius_m) {
  Footprint fp;
  for (const auto& [id, p] : formation_shape(f, d_m)) {
    if (id == f.leader_id) continue;
    fp.left_m = std::max(fp.left_m, p.y() + body_radius_m);
    fp.right_m = std::max(fp.right_m, -p.y() + body_radius_m);
    fp.behind_m = std::max(fp.behind_m, -p.x() + body_radius_m);
  }
  return fp;
}

std::optional<FollowerSpec> reattach_spec(const Formation& f, int self, std::span<const LiveRobot> live,
                                          const Vec2& self_position, double d_m) {
  // Robots that follow `self`, directly or not, must not become its leader (no cycles).
  std::set<int> below{self};
  for (const auto& spec : f.followers)
    for (int l : spec.leaders())
      if (below.count(l) != 0U) below.insert(spec.id);
  const std::map<int, Vec2> shape = formation_shape(f, d_m);
  const auto self_shape = shape.find(self);
  if (self_shape == shape.end()) return std::nullopt;
  const LiveRobot* best = nullptr;
  double best_d2 = std::numeric_limits<double>::infinity();
  for (const auto& r : live) {
    if (below.count(r.id) != 0U || shape.count(r.id) == 0U) continue;
    const double d2 = (r.position - self_position).squaredNorm();
    if (d2 < best_d2) {
      best_d2 = d2;
      best = &r;
    }
  }
  if (best == nullptr) return std::nullopt;
  // Set points from the shape: the follower's offset point relative to the new leader's axle centre.
  const Vec2 rel = self_shape->second + Vec2(d_m, 0.0) - shape.at(best->id);
  if (rel.norm() < 1e-6) return std::nullopt;
  return FollowerSpec{self, LPsiSpec{best->id, rel.norm(), std::atan2(rel.y(), rel.x()), BearingFrame::Leader}};
}

namespace {
constexpr std::array<const char*, 8> kPresets{"triangle", "horizontal_line", "vertical_line", "abreast",
                                              "column",   "wedge",           "grid",          "circle"};

// Set points of the leader-referenced presets: each follower's offset point in the leader frame
// (x forward, y left), the k-th follower (1-based) of n robots. Every follower keeps them by l-psi to
// the leader itself (docs/CONTROL.md: a chain amplifies noise down its length; a star does not).
Vec2 preset_slot(const std::string& name, std::size_t k, std::size_t n, double spacing_m) {
  const double side = k % 2 == 1 ? 1.0 : -1.0;  // alternate sides at growing distance: +1, -1, +2, -2, ...
  const auto rank = static_cast<double>((k + 1) / 2);
  if (name == "abreast") return {0.0, side * rank * spacing_m};
  if (name == "column") return {-static_cast<double>(k) * spacing_m, 0.0};
  if (name == "wedge") return rank * spacing_m * Vec2(-std::cos(kPi / 6.0), side * std::sin(kPi / 6.0));
  if (name == "circle") {
    // The leader at the front of a circle whose neighbours are spacing_m apart (chord).
    const double r = spacing_m / (2.0 * std::sin(kPi / static_cast<double>(std::max<std::size_t>(n, 3))));
    const double a = 2.0 * kPi * static_cast<double>(k) / static_cast<double>(n);
    return Vec2(-r, 0.0) + r * Vec2(std::cos(a), std::sin(a));
  }
  // grid: rows of ceil(sqrt(n)) behind the front row, each row centred; the leader takes the front row's
  // middle place and the followers the others in order.
  const auto cols = static_cast<std::size_t>(std::ceil(std::sqrt(static_cast<double>(n)) - 1e-9));
  auto place = [&](std::size_t j) {
    const std::size_t row = j / cols;
    const std::size_t in_row = std::min(cols, n - row * cols);
    const double col = static_cast<double>(j % cols) - static_cast<double>(in_row - 1) / 2.0;
    return Vec2(-static_cast<double>(row) * spacing_m, col * spacing_m);
  };
  const std::size_t leader_place = (std::min(cols, n) - 1) / 2;
  return place(k <= leader_place ? k - 1 : k) - place(leader_place);
}

}  // namespace

std::span<const char* const> preset_names() { return kPresets; }

Result<Formation> formation_preset(const std::string& name, std::span<const int> ids, double spacing_m, double d_m) {
  auto fail = [](std::string msg) { return Result<Formation>::failure(std::move(msg)); };
  if (std::find(kPresets.begin(), kPresets.end(), name) == kPresets.end()) {
    std::string list;
    for (const char* p : kPresets) list += (list.empty() ? "" : ", ") + std::string(p);
    return fail("unknown formation preset '" + name + "' (known: " + list + ")");
  }
  if (ids.empty()) return fail("a formation needs at least the leader");
  if (!(spacing_m > 0.0)) return fail("spacing must be > 0");
  Formation f;
  f.leader_id = ids[0];
  const std::size_t n = ids.size();
  // k-th follower (1-based) alternates sides at growing distance: +1, -1, +2, -2, ...
  auto side_rank = [](std::size_t k) { return std::pair{k % 2 == 1 ? 1.0 : -1.0, static_cast<double>((k + 1) / 2)}; };

  if (name == "triangle") {
    if (n != 3) return fail("triangle needs exactly 3 robots (use wedge or offsets for more)");
    // The paper's: robot 2 l-psi to 1 at [l, 1.3 pi], robot 3 l-l to 1 and 2 at [l, l], behind-left.
    f.followers.push_back({ids[1], LPsiSpec{ids[0], spacing_m, wrap_angle(1.3 * kPi), BearingFrame::Leader}});
    const Vec2 p2 = spacing_m * unit(1.3 * kPi) - Vec2(d_m, 0.0);
    const Vec2 p3 = circle_intersection(Vec2::Zero(), spacing_m, p2, spacing_m, -1);
    f.followers.push_back({ids[2], LLSpec{ids[0], ids[1], spacing_m, spacing_m, cross(p2, p3) >= 0.0 ? 1 : -1}});
    return f;
  }
  if (name == "horizontal_line" || name == "vertical_line") {
    // World-aligned (the paper's lines): followers at +-k spacing along the floor's x (or y) axis.
    const double base = name == "horizontal_line" ? 0.0 : kPi / 2.0;
    for (std::size_t k = 1; k < n; ++k) {
      const auto [side, rank] = side_rank(k);
      f.followers.push_back(
          {ids[k], LPsiSpec{ids[0], rank * spacing_m, wrap_angle(side > 0 ? base + kPi : base), BearingFrame::World}});
    }
    return f;
  }
  std::vector<ShapeSlot> slots;
  for (std::size_t k = 1; k < n; ++k) slots.push_back({ids[k], preset_slot(name, k, n, spacing_m), {}});
  return formation_from_shape(ids[0], slots, d_m);
}

namespace {

// The assignment of rows to columns that makes the sum of cost[r][c] smallest (square n x n, row-major):
// the Hungarian method with potentials (Kuhn-Munkres, O(n^3)). Returns the column of each row.
std::vector<std::size_t> min_cost_assignment(const std::vector<double>& cost, std::size_t n) {
  const double inf = std::numeric_limits<double>::infinity();
  // 1-based potentials u (rows), v (columns); way/match over columns, column 0 a sentinel.
  std::vector<double> u(n + 1, 0.0), v(n + 1, 0.0), min_to(n + 1);
  std::vector<std::size_t> row_of(n + 1, 0), way(n + 1, 0);
  std::vector<char> used(n + 1);
  for (std::size_t r = 1; r <= n; ++r) {
    row_of[0] = r;
    std::size_t c0 = 0;
    std::fill(min_to.begin(), min_to.end(), inf);
    std::fill(used.begin(), used.end(), 0);
    do {
      used[c0] = 1;
      const std::size_t r0 = row_of[c0];
      double delta = inf;
      std::size_t c1 = 0;
      for (std::size_t c = 1; c <= n; ++c) {
        if (used[c]) continue;
        const double cur = cost[(r0 - 1) * n + (c - 1)] - u[r0] - v[c];
        if (cur < min_to[c]) {
          min_to[c] = cur;
          way[c] = c0;
        }
        if (min_to[c] < delta) {
          delta = min_to[c];
          c1 = c;
        }
      }
      for (std::size_t c = 0; c <= n; ++c) {
        if (used[c]) {
          u[row_of[c]] += delta;
          v[c] -= delta;
        } else {
          min_to[c] -= delta;
        }
      }
      c0 = c1;
    } while (row_of[c0] != 0);
    do {  // flip the augmenting path
      const std::size_t c1 = way[c0];
      row_of[c0] = row_of[c1];
      c0 = c1;
    } while (c0 != 0);
  }
  std::vector<std::size_t> col_of(n, 0);
  for (std::size_t c = 1; c <= n; ++c)
    if (row_of[c] != 0) col_of[row_of[c] - 1] = c - 1;
  return col_of;
}

}  // namespace

Result<std::vector<int>> assign_preset_slots(const std::string& name, std::span<const int> ids, double spacing_m,
                                             double d_m, const Pose2& leader, const std::map<int, Vec2>& at) {
  auto f = formation_preset(name, ids, spacing_m, d_m);
  if (!f) return f.error();
  std::vector<int> order(ids.begin(), ids.end());
  // Slot k (1-based) is ids[k]'s set point in the default order; only robots with a position move.
  const std::map<int, Vec2> shape = formation_shape(*f, d_m, leader);
  std::vector<std::size_t> slots;  // indices k in `order` of the slots that take part
  for (std::size_t k = 1; k < order.size(); ++k)
    if (at.count(order[k]) != 0U && shape.count(order[k]) != 0U) slots.push_back(k);
  const std::size_t n = slots.size();
  if (n < 2) return order;
  std::vector<double> cost(n * n);
  for (std::size_t r = 0; r < n; ++r)
    for (std::size_t c = 0; c < n; ++c)
      cost[r * n + c] = (at.at(order[slots[r]]) - shape.at(order[slots[c]])).squaredNorm();
  const std::vector<std::size_t> col_of = min_cost_assignment(cost, n);
  std::vector<int> assigned = order;
  for (std::size_t r = 0; r < n; ++r) assigned[slots[col_of[r]]] = order[slots[r]];
  return assigned;
}

}  // namespace jetswarm::control
