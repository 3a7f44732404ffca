// Commands in flight, for every operator tool (swarm-dashboard, swarmctl): each is republished until
// every expected robot echoes its seq in its state (a single publish can be lost while a connection
// is made), or until its timeout; who confirmed and what the others said is kept per robot.
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "jetswarm/bus/messages.hpp"

namespace jetswarm::delivery {

/// The seq a robot's state echoes for the command topic `topic` (cmd/formation, cmd/goal, ...).
std::uint64_t echoed_seq(const bus::RobotState& state, std::string_view topic);

/// The group a command is for (cmd/formation, goal, path, params; "" = the default group); nullopt for
/// the e-stop and non-commands.
std::optional<std::string> group_of(const bus::Message& command);
/// Whether a robot with `state`, heard while a command's robots are being discovered, is expected to
/// confirm it: for a goal, path or params command only the robots whose state shows the command's group.
bool discovers(const bus::Message& command, const bus::RobotState& state);

struct CommandOptions {
  double repeat_every_s = 0.5;
  double estop_repeat_every_s = 0.2;  // a stop is worth more traffic
  double timeout_s = 5.0;
  std::size_t keep_finished = 12;  // how many finished commands are still listed
};

enum class CommandStatus { pending, confirmed, timed_out, superseded, no_robots };
std::string_view to_string(CommandStatus status);

/// What submit() hands back.
struct Submitted {
  std::uint64_t seq = 0;
  std::string topic;
  std::vector<int> expected;
};

/// One command's delivery so far.
struct CommandReport {
  std::uint64_t seq = 0;
  std::string topic;
  CommandStatus status = CommandStatus::pending;
  std::vector<int> expected;  // sorted
  std::set<int> confirmed;
  std::set<int> heard;                    // expected robots with a state since the submit
  std::map<int, std::string> last_error;  // the latest error of each unconfirmed robot that had one
};

class CommandTracker {
 public:
  explicit CommandTracker(CommandOptions options = {});

  /// Assigns a seq (milliseconds of wall-clock time, increasing: robots accept any new seq, and a
  /// restarted tool keeps counting up) and queues the command for publishing now. A pending command
  /// on the same topic is superseded: republishing it would undo the new one. With
  /// `discover_until_s`, every robot whose state arrives before then is expected too (a sender that
  /// does not know the robots yet), and the command is not confirmed before then; discovery ends at
  /// the first due() from that time on.
  Submitted submit(bus::Message command, std::vector<int> expected, double now_s,
                   std::optional<double> discover_until_s = std::nullopt);
  /// Commands to publish now (new ones and repeats); marks timeouts and ends discoveries.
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
  /// Everything known of a command's delivery by seq, if it is still listed.
  std::optional<CommandReport> report(std::uint64_t seq) const;

 private:
  struct Entry : CommandReport {
    bus::Message message;
    double created_s = 0.0;
    double next_publish_s = 0.0;
    double finished_s = 0.0;
    std::optional<double> discover_until_s;  // reset when discovery ends
  };
  std::uint64_t next_seq();
  const Entry* find(std::uint64_t seq) const;

  CommandOptions options_;
  mutable std::mutex mutex_;
  std::deque<Entry> entries_;  // newest first
  std::uint64_t last_seq_ = 0;
  std::uint64_t published_ = 0;
};

}  // namespace jetswarm::delivery
