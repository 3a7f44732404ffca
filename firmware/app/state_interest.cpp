#include "jetswarm/fw/state_interest.hpp"

namespace jetswarm::fw {

const StateInterest::Change& StateInterest::update(const std::vector<int>& used, std::size_t robots_in_poses,
                                                   double now_s) {
  change_ = Change{};
  if (used.empty() || used.size() + 1 >= robots_in_poses) {  // it reads them all: no filtering
    set_all(true);
    return change_;
  }
  for (int id : used) {
    const bool fresh = !last_used_s_.contains(id);
    double* last_used = last_used_s_.find_or_add(id);
    if (!last_used) continue;  // no robot id (outside uint16): no state/<id>/ to subscribe to
    *last_used = now_s;
    if (fresh) change_.subscribe.push_back(id);
  }
  set_all(false);
  last_used_s_.erase_if([&](int id, double last_used) {
    if (now_s - last_used <= kLinger_s) return false;
    change_.unsubscribe.push_back(id);
    return true;
  });
  return change_;
}

void StateInterest::set_all(bool all) {
  if (all == all_) return;
  (all ? change_.all_on : change_.all_off) = true;
  all_ = all;
}

}  // namespace jetswarm::fw
