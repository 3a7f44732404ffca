// Leader-follower formation control: separation-bearing (l-psi) and separation-separation (l-l)
// followers on the offset point P = p + d e(theta) (paper eqs 25-35, re-derived in DESIGN 3.3).
#pragma once

#include <map>
#include <optional>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include "jetswarm/geometry.hpp"
#include "jetswarm/result.hpp"

namespace jetswarm::control {

/// What a follower knows of one of its leaders: its pose now and the twist it applies (from its state).
struct LeaderState {
  Pose2 pose;
  Twist twist;
};

/// Bearing psi measured in the leader's frame (the paper's triangle), or phi fixed in the world
/// frame (the paper's horizontal and vertical lines: all robots end at the same y, or x).
enum class BearingFrame { Leader, World };

/// Follower keeps l = |P_j - p_i| and bearing psi (or world bearing phi) to leader i.
struct LPsiSpec {
  int leader = 0;
  double l_m = 0.0;
  double psi_rad = 0.0;
  BearingFrame frame = BearingFrame::Leader;
};

/// Follower keeps l_ik and l_jk to leaders i and j; side = +1 when P_k lies left of the line p_i -> p_j,
/// -1 right (the set points fix P_k only up to this mirror image).
struct LLSpec {
  int leader_i = 0;
  int leader_j = 0;
  double l_ik_m = 0.0;
  double l_jk_m = 0.0;
  int side = 1;
};

struct FollowerSpec {
  int id = 0;
  std::variant<LPsiSpec, LLSpec> law;
  /// Leader ids this follower needs (one for l-psi, two for l-l).
  std::vector<int> leaders() const;
};

/// A formation: a directed acyclic graph rooted at the leader; followers are listed in an order
/// where every follower's leaders come before it.
struct Formation {
  int leader_id = 0;
  std::vector<FollowerSpec> followers;
  const FollowerSpec* find(int id) const;
};

struct FormationGains {
  double k_l_per_s = 1.0;
  double k_psi_per_s = 1.0;
  double ki_l_per_s2 = 0.3;  // integral action against wheel bias (0 = the paper's law)
  double ki_psi_per_s2 = 0.3;
  double integral_limit_l_mps = 0.05;
  double integral_limit_psi_radps = 0.3;
  double integrate_above_mps = 0.005;  // integrate only while the leader moves (anti-windup)
  double ll_switch_below = 0.3;        // |S| below this: l-l hands over to l-psi (DESIGN 3.3) ...
  double ll_resume_above = 0.4;        // ... and takes over again above this (hysteresis)
  double min_l_m = 0.02;               // l is clamped here where it divides
};

/// l, psi (leader frame) and gamma of follower point P_j with respect to leader i.
struct LPsiMeasure {
  double l_m;
  double psi_rad;
  double gamma_rad;
};
LPsiMeasure measure_lpsi(const Pose2& leader, const Pose2& follower, double d_m);

/// The paper's kinematics: (l_dot, psi_dot) for leader twist u_i and follower twist u_j.
struct LPsiRates {
  double l_dot_mps;
  double psi_dot_radps;
};
LPsiRates lpsi_kinematics(const Pose2& leader, const Twist& u_i, const Pose2& follower, const Twist& u_j, double d_m);

/// l-psi law (division-free form): the follower twist that gives l_dot = p_l, psi_dot = p_psi.
/// For BearingFrame::World, p_psi is the rate of the world bearing and r2 loses its + w_i term.
Twist lpsi_law(const LeaderState& leader, const Pose2& follower, double d_m, double p_l, double p_psi,
               BearingFrame frame, double min_l_m);

/// l-l law: the follower twist that gives l_ik_dot = p_ik, l_jk_dot = p_jk. Needs |S| > 0; returns
/// nullopt when S is too small to divide by.
struct LLResult {
  Twist twist;
  double s;  // S = sin(gamma_jk - gamma_ik)
};
std::optional<LLResult> ll_law(const LeaderState& li, const LeaderState& lj, const Pose2& follower, double d_m,
                               double p_ik, double p_jk, double min_abs_s);

/// S = sin(gamma_jk - gamma_ik) for the current poses; its sign is the side of P_k.
double ll_s(const Pose2& li, const Pose2& lj, const Pose2& follower, double d_m);

/// Where the follower's offset point should be, given its leaders' actual poses. For l-l, the
/// intersection of the two circles on the spec's side (nearest compromise when they do not meet).
Vec2 target_point(const FollowerSpec& spec, std::span<const Pose2> leader_poses);

/// One follower's controller: the law, its integral states and the l-l / l-psi hand-over.
class FollowerController {
 public:
  FollowerController(FollowerSpec spec, FormationGains gains, double d_m);

  struct Output {
    Twist twist;
    Vec2 target_point;
    bool fallback = false;  // l-l currently handed over to l-psi (near-singular or wrong side)
    double s = 0.0;         // l-l only
  };
  /// `leaders` in the order of spec.leaders(); dt_s is the time since the last update (integration).
  Output update(const Pose2& self, std::span<const LeaderState> leaders, double dt_s);
  void reset();
  const FollowerSpec& spec() const { return spec_; }

 private:
  double integrate(double& state, double error, double ki, double limit, double dt_s, bool moving) const;

  FollowerSpec spec_;
  FormationGains gains_;
  double d_m_;
  double int_a_ = 0.0;  // l (l-psi) or l_ik (l-l)
  double int_b_ = 0.0;  // psi (l-psi) or l_jk (l-l)
  bool fallback_ = false;
};

/// Checks a formation: unique follower ids, no follower is the leader, every leader id known and
/// listed before its follower, l-l leaders distinct, finite positive distances; the error names the robot.
Result<> validate(const Formation& f, std::span<const int> robot_ids);

/// A follower's target for its offset point, in the leader's frame, and how it is held.
struct ShapeSlot {
  int id = 0;
  Vec2 offset_m;             // P_j target in the leader frame (x forward, y left)
  std::vector<int> leaders;  // empty or {root}: l-psi to the root; {i}: l-psi to i; {i, j}: l-l
};

/// Converts offsets in the leader frame to l-psi / l-l specs, assuming followers aligned with the
/// leader (true while the formation drives forward). Leaders listed in a slot must precede it.
Formation formation_from_shape(int leader_id, std::span<const ShapeSlot> slots, double d_m);

/// Presets: "triangle" (the paper's: l-psi then l-l, [l, 1.3 pi, l, l]), "horizontal_line" and
/// "vertical_line" (world-aligned, the paper's), "abreast" and "column" (leader-frame line across and
/// behind), "wedge". `ids` begins with the leader. An error saying why when it does not apply.
Result<Formation> formation_preset(const std::string& name, std::span<const int> ids, double spacing_m, double d_m);

/// How far the formation's bodies reach beyond the leader's axle centre to its left and right (leader
/// frame, headings aligned), for the leader's limit cycle to go around obstacles with the whole formation.
struct Footprint {
  double left_m = 0.0;
  double right_m = 0.0;
  double behind_m = 0.0;  // how far the rearmost body reaches behind the leader's axle
};
Footprint formation_footprint(const Formation& f, double d_m, double body_radius_m);

/// Every robot's axle centre in the leader's frame with the formation at its set points.
std::map<int, Vec2> formation_shape(const Formation& f, double d_m);
/// The same with the leader at `leader` (world frame): world-frame bearings stay world-aligned.
std::map<int, Vec2> formation_shape(const Formation& f, double d_m, const Pose2& leader);

/// A robot whose pose and state are fresh.
struct LiveRobot {
  int id = 0;
  Vec2 position;
};
/// A follower whose leader is lost re-attaches (l-psi) to the nearest live robot of its formation that
/// does not follow it, directly or not, with set points from the formation's shape. nullopt: none.
std::optional<FollowerSpec> reattach_spec(const Formation& f, int self, std::span<const LiveRobot> live,
                                          const Vec2& self_position, double d_m);

/// The preset's members reordered so that each follower takes the slot that makes the sum of squared
/// distances from the robots' axle centres (`at`, world frame) to their set points smallest, with the
/// leader at `leader` (the Hungarian method, O(n^3): 100 robots in about a millisecond). With this
/// assignment the straight paths from robots to set points do not cross (Turpin, Michael and Kumar,
/// "CAPT", 2014), where the default order sends robots across the whole formation. `ids` begins with
/// the leader, which keeps its place; a robot missing from `at` keeps its place in the order. The same
/// error as formation_preset when the preset does not apply.
Result<std::vector<int>> assign_preset_slots(const std::string& name, std::span<const int> ids, double spacing_m,
                                             double d_m, const Pose2& leader, const std::map<int, Vec2>& at);

/// The names formation_preset accepts.
std::span<const char* const> preset_names();

}  // namespace jetswarm::control
