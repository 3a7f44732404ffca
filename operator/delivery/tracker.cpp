#include "jetswarm/delivery/tracker.hpp"

#include <algorithm>
#include <chrono>
#include <nlohmann/json.hpp>

namespace jetswarm::delivery {

std::uint64_t echoed_seq(const bus::RobotState& state, std::string_view topic) {
  if (topic == bus::kFormationTopic) return state.echoed.formation;
  if (topic == bus::kGoalTopic) return state.echoed.goal;
  if (topic == bus::kPathTopic) return state.echoed.path;
  if (topic == bus::kParamsTopic) return state.echoed.params;
  if (topic == bus::kExternalTopic) return state.echoed.external;
  return state.echoed.estop;
}

std::optional<std::string> group_of(const bus::Message& m) {
  const std::string* g = bus::command_group(m);
  return g ? std::optional<std::string>(*g) : std::nullopt;
}

bool discovers(const bus::Message& command, const bus::RobotState& state) {
  // A goal, path or params command is for the robots its group has; a formation defines its group, so
  // every robot may take part (a preset without members is laid over all); the e-stop is everyone's.
  if (std::holds_alternative<bus::FormationCmd>(command) || std::holds_alternative<bus::EstopCmd>(command)) return true;
  // cmd/external names its members, and only they echo it.
  if (const auto* x = std::get_if<bus::ExternalCmd>(&command))
    return std::find(x->members.begin(), x->members.end(), state.id) != x->members.end();
  const auto group = group_of(command);
  return !group || state.group == group;
}

namespace {

/// A resume the robot heard (it echoes the seq) that left it e-stopped: engages it does not name hold it.
bool still_stopped(const bus::Message& command, const bus::RobotState& state) {
  const auto* e = std::get_if<bus::EstopCmd>(&command);
  return e && !e->engaged() && !state.estop_engages.empty() && state.echoed.estop == e->seq;
}

}  // namespace

std::string_view to_string(CommandStatus status) {
  switch (status) {
    case CommandStatus::pending: return "pending";
    case CommandStatus::confirmed: return "confirmed";
    case CommandStatus::timed_out: return "timed_out";
    case CommandStatus::superseded: return "superseded";
    case CommandStatus::no_robots: return "no_robots";
  }
  return "?";
}

CommandTracker::CommandTracker(CommandOptions options) : options_(options) {}

std::uint64_t CommandTracker::next_seq() {
  const auto ms = static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count());
  last_seq_ = std::max(ms, last_seq_ + 1);
  return last_seq_;
}

Submitted CommandTracker::submit(bus::Message command, std::vector<int> expected, double now_s,
                                 std::optional<double> discover_until_s) {
  std::lock_guard lock(mutex_);
  Entry e;
  e.seq = next_seq();
  *bus::command_seq(command) = e.seq;  // submit() is given commands only
  e.topic = bus::topic_of(command);
  e.message = std::move(command);
  std::sort(expected.begin(), expected.end());
  e.expected = std::move(expected);
  e.created_s = now_s;
  e.next_publish_s = now_s;
  e.discover_until_s = discover_until_s;
  for (auto& old : entries_) {
    // Groups' commands are independent: only the same topic for the same group is superseded.
    if (old.topic == e.topic && group_of(old.message) == group_of(e.message) && old.status == CommandStatus::pending) {
      old.status = CommandStatus::superseded;
      old.finished_s = now_s;
    }
  }
  Submitted out{e.seq, e.topic, e.expected};
  entries_.push_front(std::move(e));
  std::size_t finished = 0;
  for (auto it = entries_.begin(); it != entries_.end();) {
    if (it->status != CommandStatus::pending && ++finished > options_.keep_finished) {
      it = entries_.erase(it);
    } else {
      ++it;
    }
  }
  return out;
}

std::vector<bus::Message> CommandTracker::due(double now_s) {
  std::lock_guard lock(mutex_);
  std::vector<bus::Message> out;
  for (auto& e : entries_) {
    if (e.status != CommandStatus::pending) continue;
    if (e.discover_until_s && now_s >= *e.discover_until_s) {
      e.discover_until_s.reset();
      if (!e.expected.empty() && e.confirmed.size() == e.expected.size()) {
        e.status = CommandStatus::confirmed;
        continue;
      }
    }
    if (now_s - e.created_s > options_.timeout_s) {
      e.status = e.expected.empty() ? CommandStatus::no_robots : CommandStatus::timed_out;
      e.finished_s = now_s;
      continue;
    }
    if (now_s < e.next_publish_s) continue;
    out.push_back(e.message);
    ++published_;
    e.next_publish_s = now_s + (e.topic == bus::kEstopTopic ? options_.estop_repeat_every_s : options_.repeat_every_s);
  }
  // Oldest first: a newer command on another topic must not be overtaken by an older one.
  std::reverse(out.begin(), out.end());
  return out;
}

namespace {

// "cmd/params 7 refused: ..." names the command a robot refused (robot_app.cpp): its "cmd/params 7 ", or "".
std::string named_command(const std::string& part) {
  if (!part.starts_with("cmd/")) return {};
  const auto space = part.find(' ');
  if (space == std::string::npos) return {};
  auto end = space + 1;
  while (end < part.size() && part[end] >= '0' && part[end] <= '9') ++end;
  if (end == space + 1 || part.compare(end, 8, " refused") != 0) return {};
  return part.substr(0, end + 1);
}

// The parts of a robot's last_error (joined by "; ", one per source) that may explain why it did not echo this
// command: all but the refusals of other commands. An earlier refusal of an unrelated command must never be
// quoted as this one's.
std::string errors_about(const std::string& last_error, const std::string& topic, std::uint64_t seq) {
  const std::string mine = topic + " " + std::to_string(seq) + " ";
  std::string out;
  std::size_t start = 0;
  while (start < last_error.size()) {
    const auto end = std::min(last_error.find("; ", start), last_error.size());
    const std::string part = last_error.substr(start, end - start);
    const std::string named = named_command(part);
    if (!part.empty() && (named.empty() || named == mine)) out += (out.empty() ? "" : "; ") + part;
    start = end + 2;
  }
  return out;
}

}  // namespace

void CommandTracker::on_state(const bus::RobotState& state) {
  std::lock_guard lock(mutex_);
  for (auto& e : entries_) {
    if (e.status != CommandStatus::pending) continue;
    const int id = state.id;
    const auto at = std::lower_bound(e.expected.begin(), e.expected.end(), id);
    if (at == e.expected.end() || *at != id) {
      if (!e.discover_until_s || !discovers(e.message, state)) continue;
      e.expected.insert(at, id);  // heard while discovering
    }
    e.heard.insert(id);
    if (still_stopped(e.message, state)) {
      e.last_error[id] = "still e-stopped by " + std::to_string(state.estop_engages.size()) +
                         " engage(s) this resume does not name (an e-stop pressed since, or the robot restarted): "
                         "resume again";
    } else if (echoed_seq(state, e.topic) == e.seq) {
      e.confirmed.insert(id);
      e.last_error.erase(id);
    } else if (auto why = errors_about(state.last_error, e.topic, e.seq); !why.empty()) {
      e.last_error[id] = std::move(why);
    } else {
      e.last_error.erase(id);
    }
    if (!e.discover_until_s && e.confirmed.size() == e.expected.size()) {
      e.status = CommandStatus::confirmed;
    }
  }
}

std::string CommandTracker::report_json(double now_s) const {
  std::lock_guard lock(mutex_);
  nlohmann::json list = nlohmann::json::array();
  for (const auto& e : entries_) {
    nlohmann::json robots = nlohmann::json::array();
    for (int id : e.expected) {
      nlohmann::json r = {{"id", id}, {"confirmed", e.confirmed.count(id) != 0U}};
      if (const auto it = e.last_error.find(id); it != e.last_error.end()) r["error"] = it->second;
      robots.push_back(r);
    }
    const auto group = group_of(e.message);
    list.push_back({{"seq", e.seq},
                    {"topic", e.topic},
                    {"group", group ? nlohmann::json(*group) : nlohmann::json(nullptr)},  // null: the e-stop's
                    {"status", to_string(e.status)},
                    {"age_s", now_s - e.created_s},
                    {"robots", robots}});
  }
  return list.dump();
}

std::uint64_t CommandTracker::published() const {
  std::lock_guard lock(mutex_);
  return published_;
}

const CommandTracker::Entry* CommandTracker::find(std::uint64_t seq) const {
  for (const auto& e : entries_)
    if (e.seq == seq) return &e;
  return nullptr;
}

std::optional<CommandStatus> CommandTracker::status(std::uint64_t seq) const {
  std::lock_guard lock(mutex_);
  const Entry* e = find(seq);
  return e != nullptr ? std::optional(e->status) : std::nullopt;
}

std::optional<CommandReport> CommandTracker::report(std::uint64_t seq) const {
  std::lock_guard lock(mutex_);
  const Entry* e = find(seq);
  return e != nullptr ? std::optional<CommandReport>(*e) : std::nullopt;
}

}  // namespace jetswarm::delivery
