// What the page shows, coalesced: the newest message of every topic the dashboard follows, turned
// into one JSON snapshot on demand. The bus thread only overwrites (never waits for a browser); each
// event stream takes the newest snapshot when it is ready for one, at most `rate_hz` times a second,
// so a slow browser skips states instead of backing anything up.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <vector>

#include "jetswarm/bus/clock_sync.hpp"
#include "jetswarm/bus/fusion.hpp"
#include "jetswarm/bus/messages.hpp"
#include "jetswarm/delivery/engages_seen.hpp"

namespace jetswarm::dashboard {

struct LiveOptions {
  double offset_d_m = 0.05;         // robots' offset point, for formation distances and set points
  double link_stale_after_s = 0.5;  // no state for this long: link "stale"
  double link_lost_after_s = 2.0;   // ... and "lost"
  double safety_margin_m = 0.1;     // drawn around obstacles (the avoidance's robot radius)
};

/// A stream's next send time after a send that started at `start_s` for the deadline `deadline_s`: the
/// next step of a fixed grid of `period_s`, so neither the time a snapshot takes to make and write nor
/// a late wake-up slows the rate (paced from the end of each send, the stream fell below `--stream-hz`
/// by the cost of every send); started a whole period late or more (idle, nothing new), the grid
/// starts again from that send (no burst to catch up).
double next_stream_deadline(double deadline_s, double start_s, double period_s);

/// The e-stop's word as the page shows it: `{"seq", "engaged", "engages", "version"}`, or `null` before any
/// e-stop word was heard. Its version is bumped only when the word changes, so that a stream can send it
/// the moment it changes, on its own and ahead of the next snapshot (and the page can tell the newer of
/// the word in an event and the one in a snapshot).
struct EstopWord {
  std::uint64_t version = 0;
  std::string json = "null";
};

/// One snapshot and the version of the state it was made from, with the e-stop word it holds.
struct Snapshot {
  std::uint64_t version = 0;
  std::shared_ptr<const std::string> json;
  EstopWord estop;
};

/// What a stream has sent (or waits to be newer than): the state's version and the e-stop word's.
struct StreamVersions {
  std::uint64_t state = 0;
  std::uint64_t estop = 0;
};

class LiveState {
 public:
  explicit LiveState(LiveOptions options = {});

  /// Takes one received message (arrival time `now_s`, the dashboard's monotonic clock).
  void apply(const bus::Message& message, double now_s);
  /// Extra JSON merged into every snapshot under "commands" (the tracker's report).
  void set_commands_json(std::string json);

  /// Bumped by every apply(); a stream sends when it changed.
  std::uint64_t version() const;
  /// The snapshot of the current version (made once per version, shared by every stream).
  Snapshot snapshot(double now_s);
  /// Waits until version() > `after` or `timeout_s` passed or stop() was called; the version then.
  std::uint64_t wait_newer(std::uint64_t after, double timeout_s);
  /// Waits until the e-stop word is newer than `after.estop` or (with `state_too`) the state is newer
  /// than `after.state`, or `timeout_s` passed, or stop(); both versions then.
  StreamVersions wait_newer(StreamVersions after, double timeout_s, bool state_too);
  /// The e-stop word now.
  EstopWord estop_word(double now_s);
  /// Wakes every waiter for good (server shutdown).
  void stop();
  bool stopped() const;

  /// Robot ids heard so far (poses or state), sorted.
  std::vector<int> known_robots() const;
  /// Robots whose state arrived within link_lost_after_s of `now_s`: those that must confirm a command.
  std::vector<int> live_robots(double now_s) const;
  /// The live robots that must confirm `command`: a formation's members when it names them, a group's
  /// goal, path or params only the robots whose state shows that group (delivery::discovers).
  std::vector<int> expected_for(const bus::Message& command, double now_s) const;
  /// The resume an operator's click sends now: it names every engage seen in force (docs/PROTOCOL.md 4b).
  bus::EstopCmd resume() const;

  /// How many apply() calls so far (the coalescing ratio is this over the snapshots sent).
  std::uint64_t messages_applied() const;

 private:
  struct RobotEntry {
    std::optional<bus::RobotPose> pose;
    double pose_rx_s = 0.0;
    std::optional<bus::RobotState> state;
    double state_rx_s = 0.0;
  };
  std::string make_json(double now_s) const;
  // make_json's parts: the robots (filling `seen` with those a camera sees, `pose_of` with every pose
  // known), the commands last seen, the brokers' stats.
  void add_robots(nlohmann::json& j, double now_s, std::vector<int>& seen, std::map<int, Pose2>& pose_of) const;
  void add_commands(nlohmann::json& j, const std::vector<int>& seen, const std::map<int, Pose2>& pose_of) const;
  void add_brokers(nlohmann::json& j, double now_s) const;
  void take_poses(const bus::Poses& p, double now_s);
  // The e-stop word brought up to date (under the lock): true when it changed.
  bool refresh_estop(double now_s);

  LiveOptions options_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  bool stopped_ = false;
  std::uint64_t version_ = 0;
  std::uint64_t applied_ = 0;
  std::map<int, RobotEntry> robots_;
  std::optional<bus::Poses> poses_;
  std::optional<bus::Obstacles> obstacles_;  // every camera's list merged (circles), the last one's stamp
  bus::FrameFusion fusion_;                  // several cameras: one pose per robot, as the robots fuse them
  bus::CameraClocks clocks_;                 // ... after each camera's stamps are mapped to this clock, as theirs
  bus::ObstacleFusion obstacle_fusion_;
  // Each group's newest formation and task (a group's command never hides another's); the newest of
  // all as well, for "formation", "goal", "path" and "task" (the page before groups, swarmctl users).
  struct GroupTask {
    std::optional<bus::GoalCmd> goal;
    std::optional<bus::PathCmd> path;
    std::string task;  // "goal" or "path": the newer of the two
  };
  std::map<std::string, bus::FormationCmd> formations_;
  std::map<std::string, GroupTask> tasks_;
  std::optional<std::string> newest_formation_;  // its group
  std::optional<bus::GoalCmd> goal_;
  std::optional<bus::PathCmd> path_;
  std::string task_;  // "goal" or "path": the newer of the two
  std::optional<bus::ParamsCmd> params_;
  std::optional<bus::EstopCmd> estop_;
  delivery::EngagesSeen engages_;
  // Each broker's newest stats and their arrival, by its broker_id (a standby pair: two; a 2.1 broker: "").
  struct BrokerSeen {
    bus::BrokerStats stats;
    double rx_s = 0.0;
  };
  std::map<std::string, BrokerSeen> brokers_;
  std::string commands_json_ = "[]";
  // The word's values as last sent (nullopt: no e-stop word heard): what a change is judged on, compared before
  // any JSON is made (refresh_estop runs on every message).
  struct EstopValues {
    std::uint64_t seq = 0;
    std::size_t engages = 0;
    bool operator==(const EstopValues&) const = default;
  };
  std::optional<EstopValues> estop_values_;
  EstopWord estop_word_;
  Snapshot cached_;
};

}  // namespace jetswarm::dashboard
