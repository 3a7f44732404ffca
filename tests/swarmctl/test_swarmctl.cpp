// swarmctl as the operator runs it: a process, a real swarm-broker on ephemeral loopback ports, and
// the test on the broker's backend seeing every command that goes out, with a fake robot 1 that
// echoes each command's seq in its state (as swarm-fw does). And swarm-dashboard's command line.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <thread>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/test/bus.hpp"
#include "jetswarm/test/process.hpp"
#include "jetswarm/time.hpp"

using namespace std::chrono_literals;
using namespace jetswarm;

namespace {

double wall_ms() {
  return std::chrono::duration<double, std::milli>(std::chrono::system_clock::now().time_since_epoch()).count();
}

// One command as the test saw it on the backend.
struct Seen {
  bus::Message message;
  double at_s;        // monotonic
  double at_wall_ms;  // system clock, to compare with swarmctl's seq (its own start, in ms)
};

// The broker, the test's view of cmd/ and a robot 1 echoing every command: from its copy number
// `lost_copies` + 1 on (the copies before are as if lost on the way).
class Bus {
 public:
  explicit Bus(int lost_copies = 0) : lost_copies_(lost_copies), broker_(SWARM_BROKER_PATH, {"--log-level", "warn"}) {
    REQUIRE_FALSE(broker_.frontend.empty());
    REQUIRE_FALSE(broker_.backend.empty());
    thread_ = std::thread([this] { run(); });
    // Until both subscriptions are live at the broker (its stats come every second).
    const double until = monotonic_s() + 10.0;
    while (!live_.load() && monotonic_s() < until) std::this_thread::sleep_for(10ms);
    REQUIRE_MESSAGE(live_.load(), "the test's subscriptions were not live at the broker within 10 s");
  }
  ~Bus() {
    stop_ = true;
    thread_.join();
  }
  Bus(const Bus&) = delete;
  Bus& operator=(const Bus&) = delete;

  std::vector<Seen> seen() const {
    std::lock_guard lock(mutex_);
    return seen_;
  }
  // swarmctl with the broker's endpoints and `args`; its exit code (or -1 after 20 s).
  int swarmctl(const std::vector<std::string>& args) {
    std::vector<std::string> argv = {SWARMCTL_PATH, "--frontend", broker_.frontend, "--backend", broker_.backend};
    argv.insert(argv.end(), args.begin(), args.end());
    test::Process proc(argv);
    const auto code = proc.wait_exit(20s);
    last_stderr = proc.stderr_text();
    last_stdout.clear();
    while (auto line = proc.read_line(100ms)) last_stdout += *line + "\n";
    return code.value_or(-1);
  }
  std::string last_stderr;
  std::string last_stdout;
  // The camera: from now on `poses` goes out every 50 ms.
  void set_poses(bus::Poses poses) { set_frames({std::move(poses)}); }
  // Several cameras: each frame (one per camera_id) goes out every 50 ms, each with its next frame_seq and the
  // time it is sent as its capture stamp, as swarm-vision's do.
  void set_frames(std::vector<bus::Poses> frames) {
    std::lock_guard lock(mutex_);
    frames_ = std::move(frames);
  }
  // Camera `camera`'s PC clock runs `ahead_s` ahead of this one: its frames' stamps.
  void set_clock_ahead(std::uint16_t camera, double ahead_s) {
    std::lock_guard lock(mutex_);
    clock_ahead_s_[camera] = ahead_s;
  }

 private:
  void run() {
    zmq::context_t ctx(1);
    bus::Subscriber sub(ctx, broker_.backend);
    sub.subscribe(bus::kCommandPrefix);
    sub.subscribe(bus::kBrokerStatsTopic);
    bus::Publisher state_pub(ctx, broker_.frontend);
    bus::CommandSeqs echoed;
    std::optional<std::string> group;     // in no group until a formation names it
    std::map<std::uint64_t, int> copies;  // by seq
    double next_state_s = 0.0;
    double next_poses_s = 0.0;
    std::uint64_t frame_seq = 0;
    int stats_heard = 0;
    while (!stop_) {
      if (auto r = sub.receive(5ms)) {
        if (std::holds_alternative<bus::BrokerStats>(r->message)) {
          if (++stats_heard >= 2) live_ = true;  // the second: the robot's publisher is up too
          continue;
        }
        // Not the broker's own start-up e-stop word (seq 1, replayed to each new subscriber): swarmctl's only (its
        // seqs are wall-clock ms).
        const auto* e = std::get_if<bus::EstopCmd>(&r->message);
        if (live_ && !(e != nullptr && e->seq < 1000000)) {
          std::lock_guard lock(mutex_);
          seen_.push_back({r->message, monotonic_s(), wall_ms()});
        }
        // The copies of a command up to lost_copies_ are as if lost: not echoed.
        const bool lost = std::visit(
            [&](const auto& c) {
              if constexpr (requires { c.seq; }) {
                return ++copies[c.seq] <= lost_copies_;
              } else {
                return false;
              }
            },
            r->message);
        if (!lost) test::echo_seq(echoed, r->message);
        // Membership as swarm-fw latches it: a formation naming robot 1 makes it a member of its group.
        if (const auto* f = std::get_if<bus::FormationCmd>(&r->message); f && !lost) {
          const auto members = bus::group_members(*f);
          if (members.empty() || std::find(members.begin(), members.end(), 1) != members.end()) group = f->group;
        }
      }
      if (monotonic_s() >= next_poses_s) {
        std::vector<bus::Poses> frames;
        std::map<std::uint16_t, double> ahead;
        {
          std::lock_guard lock(mutex_);
          frames = frames_;
          ahead = clock_ahead_s_;
        }
        ++frame_seq;
        for (auto& f : frames) {
          f.frame_seq = frame_seq;
          f.capture_time_s = monotonic_s() + (ahead.contains(f.camera_id) ? ahead[f.camera_id] : 0.0);
          state_pub.publish(f);
        }
        next_poses_s = monotonic_s() + 0.05;
      }
      if (monotonic_s() >= next_state_s) {
        bus::RobotState s;
        s.id = 1;
        s.pose_age_s = 0.03;
        s.echoed = echoed;
        s.group = group;
        state_pub.publish(s);
        next_state_s = monotonic_s() + 0.02;
      }
    }
  }
  int lost_copies_;
  test::BrokerProcess broker_;
  mutable std::mutex mutex_;
  std::vector<Seen> seen_;
  std::vector<bus::Poses> frames_;
  std::map<std::uint16_t, double> clock_ahead_s_;
  std::atomic<bool> live_{false};
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace

TEST_CASE("swarmctl --timeout nan estop sends nothing: NaN is refused by every numeric option, exit 2") {
  Bus bus;
  const std::vector<std::vector<std::string>> cases = {
      {"--timeout", "nan", "estop"},
      {"--timeout", "inf", "resume"},
      {"--timeout", "-1", "estop"},
      {"--offset-d", "nan", "--robots", "1", "formation", "column"},
      {"--robots", "1", "formation", "column", "--spacing", "nan"},
      {"--robots", "1", "goal", "nan", "1"},
      {"--robots", "1", "goal", "1", "1", "--speed", "nan"},
      {"--robots", "1", "path", "1,1", "--speed", "nan"},
      {"--robots", "1", "path", "nan,1"},
      {"--robots", "1", "params", "k_l_per_s=nan"},
      {"watch", "--duration", "nan"},
  };
  for (const auto& args : cases) {
    std::string line;
    for (const auto& a : args) line += a + " ";
    CAPTURE(line);
    CHECK(bus.swarmctl(args) == 2);
  }
  std::this_thread::sleep_for(300ms);
  CHECK(bus.seen().empty());
}

TEST_CASE("swarmctl exits 2 for any bad input, not CLI11's codes 100 and up") {
  Bus bus;
  CHECK(bus.swarmctl({"--timeout", "abc", "estop"}) == 2);
  CHECK(bus.swarmctl({"--no-such-option", "estop"}) == 2);
  CHECK(bus.swarmctl({}) == 2);  // no subcommand
  CHECK(bus.swarmctl({"goal", "1"}) == 2);
  CHECK(bus.swarmctl({"--help"}) == 0);
}

TEST_CASE("swarmctl publishes goal, formation and gain values unchecked: the dashboard's rules refuse them, exit 2") {
  Bus bus;
  struct Case {
    std::vector<std::string> args;
    std::string says;
  };
  const std::vector<Case> cases = {
      {{"--robots", "1", "params", "k_l_per_s=1e308"}, "k_l_per_s = 1e+308 not in (0, 10]"},
      {{"--robots", "1", "params", "max_speed=1"}, "unknown parameter 'max_speed'"},
      {{"--robots", "1", "goal", "1e9", "0"}, "'x_m'"},
      {{"--robots", "1", "goal", "1", "1", "--speed", "50"}, "'speed_mps' = 50"},
      {{"--robots", "1", "path", "1,1", "2,1e9"}, "waypoints[1]"},
      {{"--robots", "1", "formation", "hexagon", "--leader", "1"}, "preset 'hexagon'"},
      {{"--robots", "1", "formation", "column", "--leader", "1", "--spacing", "50"}, "'spacing_m' = 50"},
      {{"--robots", "1", "formation", "column", "--leader", "7"}, "unknown robot 7"},
  };
  for (const auto& c : cases) {
    std::string line;
    for (const auto& a : c.args) line += a + " ";
    CAPTURE(line);
    CHECK(bus.swarmctl(c.args) == 2);
    CHECK(bus.last_stderr.find(c.says) != std::string::npos);
  }
  std::this_thread::sleep_for(300ms);
  CHECK(bus.seen().empty());
}

TEST_CASE("gains, goal and formation inside the bounds are published and confirmed, exit 0") {
  Bus bus;
  CHECK(bus.swarmctl({"--robots", "1", "--timeout", "5", "params", "k_l_per_s=2.5"}) == 0);
  CHECK(bus.swarmctl({"--robots", "1", "--timeout", "5", "goal", "1.5", "2", "--speed", "0.1"}) == 0);
  CHECK(bus.swarmctl({"--timeout", "5", "formation", "column", "--leader", "1"}) == 0);  // robots discovered
  int params = 0;
  for (const auto& s : bus.seen())
    if (const auto* p = std::get_if<bus::ParamsCmd>(&s.message); p && p->params.at(0).value == 2.5) ++params;
  CHECK(params >= 1);
}

TEST_CASE("every swarmctl e-stop was delayed 223 ms after start: the first copy now goes out at once") {
  Bus bus;
  const double spawned_s = monotonic_s();
  CHECK(bus.swarmctl({"--robots", "1", "--timeout", "5", "estop"}) == 0);
  const auto seen = bus.seen();
  const Seen* first = nullptr;
  for (const auto& s : seen)
    if (const auto* e = std::get_if<bus::EstopCmd>(&s.message); e && e->engaged()) {
      first = &s;
      break;
    }
  REQUIRE(first != nullptr);
  const auto seq = std::get<bus::EstopCmd>(first->message).seq;
  // swarmctl's seq is its own start (wall clock, ms, taken after parsing): from there to the copy at
  // a subscriber is its own delay plus loopback hops. The old code waited a fixed 200 ms before the
  // first copy; a connection and handshake on loopback take milliseconds, so 150 ms is a wide margin
  // for a loaded machine that still fails any fixed wait of 200 ms.
  const double own_delay_ms = first->at_wall_ms - static_cast<double>(seq);
  MESSAGE("e-stop at a subscriber " << own_delay_ms << " ms after swarmctl's own start stamp, "
                                    << (first->at_s - spawned_s) * 1000.0 << " ms after the process was started");
  CHECK(own_delay_ms < 150.0);
  std::printf(
      "FAULT_ROW|e-stop from swarmctl|every robot's e-stop (first copy at once, repeated until confirmed)|%.3f s\n",
      first->at_s - spawned_s);
  std::fflush(stdout);
}

namespace {

// The arrival times of the copies of the first command of type T that `seen` holds.
template <class T>
std::vector<double> copies_of_first(const std::vector<Seen>& seen) {
  std::vector<double> at_s;
  std::optional<std::uint64_t> seq;
  for (const auto& s : seen) {
    const auto* c = std::get_if<T>(&s.message);
    if (c == nullptr || (seq && c->seq != *seq)) continue;
    seq = c->seq;
    at_s.push_back(s.at_s);
  }
  return at_s;
}

}  // namespace

TEST_CASE("swarmctl drive: the robot's external task confirmed, then its (v, w) streamed as steps, then zero") {
  Bus bus;
  CHECK(bus.swarmctl({"--timeout", "5", "drive", "1", "0.15", "-0.5", "--duration", "0.5", "--rate", "40"}) == 0);
  const auto seen = bus.seen();
  const auto external = std::find_if(seen.begin(), seen.end(),
                                     [](const Seen& x) { return std::holds_alternative<bus::ExternalCmd>(x.message); });
  REQUIRE(external != seen.end());
  CHECK(std::get<bus::ExternalCmd>(external->message).members == std::vector<std::uint16_t>{1});
  std::vector<bus::VelocityCmd> steps;
  for (const auto& x : seen)
    if (const auto* v = std::get_if<bus::VelocityCmd>(&x.message)) {
      CHECK(x.at_s >= external->at_s);  // no step before the task is entered
      steps.push_back(*v);
    }
  // 0.5 s at 40 Hz then 0.2 s of zero: about 28 steps (a loaded machine sends fewer, never more than 30).
  REQUIRE(steps.size() >= 10);
  CHECK(steps.size() <= 30);
  for (std::size_t k = 1; k < steps.size(); ++k) {
    CHECK(steps[k].seq == steps[k - 1].seq + 1);
    CHECK(steps[k].source == steps[0].source);
  }
  REQUIRE(steps.front().entries.size() == 1);
  CHECK(steps.front().entries[0].id == 1);
  CHECK(steps.front().entries[0].a == doctest::Approx(0.15).epsilon(1e-6));
  CHECK(steps.front().entries[0].b == doctest::Approx(-0.5).epsilon(1e-6));
  CHECK(steps.back().entries[0].a == 0.0);  // it ends with zero steps: the robot stops at once, not by its timeout
  CHECK(bus.swarmctl({"drive", "1", "20", "0"}) == 2);  // 20 m/s: refused before anything is sent
}

TEST_CASE("a command whose first copies are lost is republished until the robot echoes it, exit 0") {
  Bus bus(2);  // robot 1 acts on the third copy of each command only
  CHECK(bus.swarmctl({"--robots", "1", "--timeout", "5", "goal", "1.5", "2"}) == 0);
  const auto goal = copies_of_first<bus::GoalCmd>(bus.seen());
  REQUIRE(goal.size() >= 3);
  // Repeated every 0.5 s: the third copy at least 2 x 0.5 s after the first (a loaded machine only
  // delays it; 0.1 s for the clock's and the broker's jitter).
  CHECK(goal[2] - goal[0] >= 0.9);
  CHECK(goal.size() <= 4);  // not republished once confirmed (one more may be on its way)

  CHECK(bus.swarmctl({"--robots", "1", "--timeout", "5", "estop"}) == 0);
  const auto estop = copies_of_first<bus::EstopCmd>(bus.seen());
  REQUIRE(estop.size() >= 3);
  // The e-stop every 0.1 s: its third copy 0.2 s after the first, well before a goal's 1 s.
  CHECK(estop[2] - estop[0] < 0.6);
}

TEST_CASE("a command no robot echoes is republished until the timeout, exit 1, naming the robot") {
  Bus bus(1000000);  // robot 1 never acts
  CHECK(bus.swarmctl({"--robots", "1", "--timeout", "1.6", "params", "k_l_per_s=2.5"}) == 1);
  CHECK(bus.last_stderr.find("cmd/params seq") != std::string::npos);
  CHECK(bus.last_stderr.find("not confirmed by robot(s): 1") != std::string::npos);
  const auto params = copies_of_first<bus::ParamsCmd>(bus.seen());
  CHECK(params.size() >= 3);  // at 0, 0.5, 1.0 and 1.5 s; a loaded machine may miss the last
  CHECK(params.size() <= 4);
}

TEST_CASE("swarm-dashboard took NaN for its number options: every one is refused with exit 2") {
  for (const std::string option :
       {"--stream-hz", "--max-speed", "--offset-d", "--safety-margin", "--confirm-timeout"}) {
    CAPTURE(option);
    test::Process dashboard({SWARM_DASHBOARD_PATH, "--no-token", "--listen", "127.0.0.1:0", option, "nan"});
    const auto code = dashboard.wait_exit(10s);  // a dashboard that took it would serve until killed
    CHECK(code == std::optional<int>(2));
    CHECK(dashboard.stderr_text().find(option) != std::string::npos);
  }
  test::Process bad({SWARM_DASHBOARD_PATH, "--no-such-option"});
  CHECK(bad.wait_exit(10s) == std::optional<int>(2));  // CLI11's own code was 109
  // issue 34: the endpoint's form is checked as swarmctl checks it.
  test::Process no_scheme(
      {SWARM_DASHBOARD_PATH, "--no-token", "--listen", "127.0.0.1:0", "--backend", "localhost:5556"});
  CHECK(no_scheme.wait_exit(10s) == std::optional<int>(2));
  CHECK(no_scheme.stderr_text().find("expected tcp://HOST:PORT") != std::string::npos);
}

TEST_CASE("swarmctl --group: the commands carry the group, a group's goal waits for that group's robots only") {
  Bus bus;
  CHECK(bus.swarmctl({"--timeout", "5", "formation", "column", "--group", "red", "--leader", "1"}) == 0);
  CHECK(bus.swarmctl({"--timeout", "5", "goal", "1", "1", "--group", "red"}) == 0);   // robot 1 shows red
  CHECK(bus.swarmctl({"--timeout", "2", "goal", "1", "1", "--group", "blue"}) == 1);  // no robot in blue
  CHECK(bus.last_stderr.find("no robot answered in group 'blue'") != std::string::npos);
  CHECK(bus.swarmctl({"--robots", "1", "path", "1,1", "--group", "red"}) == 0);
  CHECK(bus.swarmctl({"--robots", "1", "params", "k_l_per_s=2", "--group", "red"}) == 0);
  CHECK(bus.swarmctl({"--robots", "1", "goal", "1", "1", "--group", "a b"}) == 2);
  CHECK(bus.last_stderr.find("--group: group name 'a b'") != std::string::npos);
  std::set<std::string> groups;
  for (const auto& s : bus.seen())
    std::visit(
        [&](const auto& c) {
          if constexpr (requires {
                          c.seq;
                          c.group;
                        })
            groups.insert(std::string(bus::topic_of(s.message)) + " " + c.group);
        },
        s.message);
  CHECK(groups ==
        std::set<std::string>{"cmd/formation red", "cmd/goal red", "cmd/goal blue", "cmd/path red", "cmd/params red"});
  // The help says what a group is.
  test::Process help({SWARMCTL_PATH, "--help"});
  std::string text;
  while (auto line = help.read_line(10s)) text += *line + "\n";
  CHECK(text.find("Groups: a group is a named set of robots") != std::string::npos);
}

TEST_CASE("swarmctl formation --assign nearest: each member takes the slot where it stands, not the list's order") {
  Bus bus;
  // No camera: refused with the reason, nothing sent.
  CHECK(bus.swarmctl({"--timeout", "1", "--robots", "1", "formation", "abreast", "--leader", "1", "--members", "2,3,4",
                      "--assign", "nearest"}) == 2);
  CHECK(bus.last_stderr.find("no camera frame") != std::string::npos);
  // abreast, 0.3 m: slot 1 is 0.3 m left of the leader, slot 2 0.3 m right, slot 3 0.6 m left. Robot 4 stands
  // on slot 1, 3 on slot 2 and 2 on slot 3 (a few cm off): the members go out as 4,3,2.
  bus::Poses poses;
  poses.frame_seq = 1;
  poses.capture_time_s = monotonic_s();
  poses.robots = {{1, 0.0, 0.0, 0.0, 1.0, false},
                  {4, -0.05, 0.32, 0.0, 1.0, false},
                  {3, -0.04, -0.29, 0.0, 1.0, false},
                  {2, -0.06, 0.58, 0.0, 1.0, false}};
  bus.set_poses(poses);
  // Only robot 1 is a (fake) robot here: 2, 3 and 4 never confirm (exit 1), but the command went out.
  CHECK_MESSAGE(bus.swarmctl({"--timeout", "2", "--robots", "1,2,3,4", "formation", "abreast", "--leader", "1",
                              "--members", "2,3,4", "--assign", "nearest"}) == 1,
                bus.last_stderr);
  CHECK_MESSAGE(bus.last_stdout.find("--members 4,3,2") != std::string::npos, bus.last_stderr);
  std::vector<std::uint16_t> sent;
  for (const auto& seen : bus.seen())
    if (const auto* f = std::get_if<bus::FormationCmd>(&seen.message)) sent = f->members;
  CHECK(sent == std::vector<std::uint16_t>{4, 3, 2});
  // Not with --scenario, and only order or nearest.
  CHECK(bus.swarmctl({"formation", "--scenario", "x.toml", "--assign", "nearest"}) == 2);
  CHECK(bus.swarmctl({"formation", "abreast", "--assign", "closest"}) == 2);
}

namespace {

// watch's last table: each robot id's lines.
std::map<int, std::vector<std::string>> last_table(const std::string& out) {
  std::map<int, std::vector<std::string>> lines;
  const auto last = out.rfind("---- ");
  if (last == std::string::npos) return lines;
  std::size_t at = out.find('\n', last);
  while (at != std::string::npos && at + 1 < out.size()) {
    const std::size_t end = out.find('\n', at + 1);
    const std::string line = out.substr(at + 1, end - at - 1);
    int id = 0;
    if (std::sscanf(line.c_str(), "%d", &id) == 1) lines[id].push_back(line);
    at = end;
  }
  return lines;
}

}  // namespace

TEST_CASE("swarmctl watch: two cameras' poses of one robot are one fused line, as the robots and the dashboard fuse") {
  Bus bus;
  // Robot 1 in the overlap: camera 0 sees it at x 1.00 (quality 1), camera 1 at x 1.06 (quality 0.5, near its
  // border). Robot 2 only camera 1 sees. The fused x is the quality-weighted mean, (1.00 + 0.5 * 1.06) / 1.5 =
  // 1.020; the last frame's pose would print 1.060, the first camera's 1.000.
  bus::Poses cam0;
  cam0.camera_id = 0;
  cam0.robots = {{1, 1.00, 0.50, 0.0, 1.0, false}};
  bus::Poses cam1;
  cam1.camera_id = 1;
  cam1.robots = {{1, 1.06, 0.50, 0.0, 0.5, false}, {2, 2.00, 0.80, 0.0, 0.9, false}};
  bus.set_frames({cam0, cam1});
  CHECK_MESSAGE(bus.swarmctl({"watch", "--duration", "2"}) == 0, bus.last_stderr);
  // The last table printed: one line per robot, robot 1 from both cameras.
  const std::string& out = bus.last_stdout;
  const auto last = out.rfind("---- ");
  REQUIRE(last != std::string::npos);
  const auto lines = last_table(out);
  INFO(out.substr(last));
  REQUIRE(lines.at(1).size() == 1);
  REQUIRE(lines.at(2).size() == 1);
  double x = 0, y = 0, hdg = 0;
  int cams = 0;
  REQUIRE(std::sscanf(lines.at(1)[0].c_str(), "%*d %lf %lf %lf %d", &x, &y, &hdg, &cams) == 4);
  CHECK(x == doctest::Approx(1.020).epsilon(0.0005));  // printed to the mm
  CHECK(y == doctest::Approx(0.500).epsilon(0.0005));
  CHECK(cams == 2);
  REQUIRE(std::sscanf(lines.at(2)[0].c_str(), "%*d %lf %lf %lf %d", &x, &y, &hdg, &cams) == 4);
  CHECK(x == doctest::Approx(2.000).epsilon(0.0005));  // one camera: its pose, unchanged
  CHECK(cams == 1);
}

TEST_CASE("swarmctl watch: a camera 1 h ahead does not move the robot's pose") {
  // Cameras 0 and 1 see robot 1 at x 1.50; camera 1's PC clock is 1 h ahead. Then camera 1 hangs (no frames) and
  // the robot is at x 1.00 in camera 0's. On raw stamps camera 1's last sighting stays the newest for an hour and
  // watch printed x 1.50, 0.5 m wrong, while the robots (per-camera clock offsets) used camera 0's 1.00.
  Bus bus;
  bus.set_clock_ahead(1, 3600.0);
  bus::Poses cam0;
  cam0.camera_id = 0;
  cam0.robots = {{1, 1.50, 0.50, 0.0, 1.0, false}};
  bus::Poses cam1 = cam0;
  cam1.camera_id = 1;
  bus.set_frames({cam0, cam1});
  std::thread hang([&] {
    std::this_thread::sleep_for(1200ms);  // watch has heard both (checked below: camera 1's line)
    cam0.robots[0].x_m = 1.00;
    bus.set_frames({cam0});
  });
  const int rc = bus.swarmctl({"watch", "--duration", "3"});
  hang.join();
  CHECK_MESSAGE(rc == 0, bus.last_stderr);
  const std::string& out = bus.last_stdout;
  INFO(out.substr(out.rfind("---- ") == std::string::npos ? 0 : out.rfind("---- ")));
  const auto lines = last_table(out);
  REQUIRE(lines.contains(1));
  double x = 0, y = 0, hdg = 0;
  int cams = 0;
  REQUIRE(std::sscanf(lines.at(1)[0].c_str(), "%*d %lf %lf %lf %d", &x, &y, &hdg, &cams) == 4);
  CHECK(x == doctest::Approx(1.000).epsilon(0.0005));
  CHECK(cams == 1);
  // Camera 1 was heard, its offset estimated: about -3600 s (plus the loopback latency, far under 1 s).
  const auto cam1_line = out.rfind("camera 1: clock offset ");
  REQUIRE(cam1_line != std::string::npos);
  const double offset_s = std::stod(out.substr(cam1_line + std::strlen("camera 1: clock offset ")));
  CHECK(std::abs(offset_s + 3600.0) < 1.0);
}

namespace {
// swarmctl with `args` only, no broker: its exit code (nullopt after 10 s), stderr and how long it took.
struct Ran {
  std::optional<int> code;
  std::string err;
  double took_s;
};
Ran run_swarmctl(std::vector<std::string> args) {
  args.insert(args.begin(), SWARMCTL_PATH);
  const double start = monotonic_s();
  test::Process proc(args);
  const auto code = proc.wait_exit(10s);
  return {code, proc.stderr_text(), monotonic_s() - start};
}
}  // namespace

TEST_CASE("issue 34: a mistyped preset, gain or mode and a malformed endpoint are refused at once, exit 2, named") {
  const std::vector<std::pair<std::vector<std::string>, std::string>> mistakes = {
      {{"formation", "triangel", "--leader", "1"}, "unknown preset 'triangel' (known: triangle,"},
      {{"params", "k_l=1.5"}, "unknown parameter 'k_l' (known: k_l_per_s"},
      {{"wait", "--robot", "1", "--mode", "goal-reached"}, "unknown mode 'goal-reached' (known: idle,"},
      {{"--frontend", "localhost:5555", "estop"}, "'localhost:5555' is not an endpoint: expected tcp://HOST:PORT"},
      {{"--backend", "tcp://127.0.0.1", "watch"}, "expected tcp://HOST:PORT"},
      {{"--frontend", "tcp://127.0.0.1:5555,pc2:5555", "resume"}, "'pc2:5555' is not an endpoint"},
  };
  for (const auto& [args, says] : mistakes) {
    CAPTURE(args.front());
    CAPTURE(args.back());
    const auto r = run_swarmctl(args);
    CHECK(r.code == std::optional<int>(2));
    CHECK(r.took_s < 1.0);  // refused before any socket: no timeout waited out
    CHECK_MESSAGE(r.err.find(says) != std::string::npos, r.err);
  }
}

TEST_CASE("issue 34: a wrong broker address says no robot state was heard from it, not an empty group's message") {
  // Nothing listens on this port: what a typo in the backend's address gives.
  const std::string nowhere = "tcp://127.0.0.1:9";
  const auto goal =
      run_swarmctl({"--frontend", "tcp://127.0.0.1:8", "--backend", nowhere, "--timeout", "0.5", "goal", "1", "1"});
  CHECK(goal.code == std::optional<int>(1));
  CHECK_MESSAGE(goal.err.find("no robot state heard from " + nowhere) != std::string::npos, goal.err);
  CHECK(goal.err.find("is the broker address right") != std::string::npos);
  CHECK(goal.err.find("group ''") == std::string::npos);
  const auto wait = run_swarmctl({"--backend", nowhere, "--timeout", "0.5", "wait", "--robot", "3"});
  CHECK(wait.code == std::optional<int>(1));
  CHECK_MESSAGE(wait.err.find("no state heard from robot 3 on " + nowhere) != std::string::npos, wait.err);
}
