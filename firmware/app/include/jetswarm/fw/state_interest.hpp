// Which robots' state/<id>/ a robot subscribes to: those its RobotApp uses (state_ids_used: its formation
// and the robots near enough to constrain it), each kept kLinger_s after it was last used (no churn at the
// edge of the reach), or every robot's (the state/ prefix) while it uses all of them. Pure: swarm-fw's loop
// applies the changes to its socket, `swarm-sim run` delivers by wants().
#pragma once

#include <cstddef>
#include <vector>

#include "jetswarm/bus/id_table.hpp"

namespace jetswarm::fw {

class StateInterest {
 public:
  static constexpr double kLinger_s = 2.0;

  /// What one update changed: ids to subscribe to and to drop, and whether the whole prefix went on or off.
  struct Change {
    std::vector<int> subscribe;
    std::vector<int> unsubscribe;
    bool all_on = false;
    bool all_off = false;
  };

  /// Every robot's until the first update (nothing read yet: every robot's may matter).
  StateInterest() = default;

  /// After a `poses` was read: `used` the robots the app uses now (sorted or not), `robots_in_poses` the
  /// message's size.
  const Change& update(const std::vector<int>& used, std::size_t robots_in_poses, double now_s);

  bool all() const { return all_; }
  bool wants(int id) const { return all_ || last_used_s_.contains(id); }

 private:
  void set_all(bool all);
  bool all_ = true;
  bus::IdTable<double> last_used_s_;  // id -> when it was last used (subscribed while here)
  Change change_;
};

}  // namespace jetswarm::fw
