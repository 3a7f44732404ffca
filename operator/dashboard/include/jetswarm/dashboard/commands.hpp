// Commands in flight: each is republished until every robot that was live when it was sent echoes
// its seq in its state (as swarmctl does: a single publish can be lost while a connection is made),
// or until its timeout; the page shows, per robot, who confirmed and what the others said.
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "jetswarm/bus/messages.hpp"

namespace jetswarm::dashboard {

struct CommandOptions {
  double repeat_every_s = 0.5;
  double estop_repeat_every_s = 0.2;  // a stop is worth more traffic
  double timeout_s = 5.0;
  std::size_t keep_finished = 12;  // how many finished commands the page still lists
};

enum class CommandStatus { pending, confirmed, timed_out, superseded, no_robots };
std::string_view to_string(CommandStatus status);

/// What submit() hands back to the HTTP handler.
struct Submitted {
  std::uint64_t seq = 0;
  std::string topic;
  std::vector<int> expected;
};

class CommandTracker {
 public:
  explicit CommandTracker(CommandOptions options = {});

  /// Assigns a seq (milliseconds of wall-clock time, increasing: robots accept any new seq, and a
  /// restarted dashboard keeps counting up) and queues the command for publishing now. A pending
  /// command on the same topic is superseded: republishing it would undo the new one.
  Submitted submit(bus::Message command, std::vector<int> expected, double now_s);
  /// Commands to publish now (new ones and repeats); marks timeouts.
  std::vector<bus::Message> due(double now_s);
  /// A robot's state: confirms what it echoes.
  void on_state(const bus::RobotState& state);
  /// JSON array of recent commands, newest first: seq, topic, status, age_s, per-robot confirmation
  /// and, for the missing robots, their last error.
  std::string report_json(double now_s) const;
  /// Commands published so far (first sends and repeats).
  std::uint64_t published() const;
  /// Status of a command by seq, if it is still listed.
  std::optional<CommandStatus> status(std::uint64_t seq) const;

 private:
  struct Entry {
    std::uint64_t seq = 0;
    std::string topic;
    bus::Message message;
    std::vector<int> expected;
    std::set<int> confirmed;
    std::map<int, std::string> last_error;
    double created_s = 0.0;
    double next_publish_s = 0.0;
    double finished_s = 0.0;
    CommandStatus status = CommandStatus::pending;
  };
  std::uint64_t next_seq();

  CommandOptions options_;
  mutable std::mutex mutex_;
  std::deque<Entry> entries_;  // newest first
  std::uint64_t last_seq_ = 0;
  std::uint64_t published_ = 0;
};

}  // namespace jetswarm::dashboard
