#include "jetswarm/fw/supervise.hpp"

#include <spdlog/spdlog.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <thread>

#include "jetswarm/exit_code.hpp"
#include "jetswarm/fw/robot_wheels.hpp"
#include "jetswarm/fw/run.hpp"
#include "jetswarm/fw/sd_notify.hpp"
#include "jetswarm/fw/static_endpoint.hpp"
#include "jetswarm/stop_signal.hpp"
#include "jetswarm/time.hpp"

namespace jetswarm::fw {

namespace {

// The child's heartbeat, in memory shared with the supervisor: monotonic nanoseconds of its last tick.
struct Heartbeat {
  std::atomic<std::int64_t> last_ns{0};
};
static_assert(std::atomic<std::int64_t>::is_always_lock_free, "the heartbeat is shared between processes");

int exit_status(int wait_status) {
  return WIFEXITED(wait_status) ? WEXITSTATUS(wait_status) : 128 + WTERMSIG(wait_status);
}

}  // namespace

int supervise_robot(const RunConfig& cfg_in, const GlobalOptions& global, std::optional<double> max_duration_s) {
  RunConfig cfg = cfg_in;
  if (!resolve_static_endpoints(cfg)) return kExitBadInput;
  void* shared = ::mmap(nullptr, sizeof(Heartbeat), PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  if (shared == MAP_FAILED) {
    spdlog::error("supervisor: mmap: {}", std::strerror(errno));
    return kExitFailed;
  }
  auto* heartbeat = new (shared) Heartbeat();
  const pid_t parent = ::getpid();
  std::fflush(nullptr);
  const pid_t child = ::fork();
  if (child < 0) {
    spdlog::error("supervisor: fork: {}", std::strerror(errno));
    return kExitFailed;
  }
  if (child == 0) {
    // The control loop. If the supervisor dies, SIGTERM: the loop stops the motors itself and exits.
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (::getppid() != parent) request_stop();
    // systemd hears from the supervisor only (NotifyAccess=main): it pings while this loop ticks.
    ::unsetenv("NOTIFY_SOCKET");
    ::unsetenv("WATCHDOG_USEC");
    ::unsetenv("WATCHDOG_PID");
    const int code = run_robot(cfg, global, max_duration_s,
                               [heartbeat] { heartbeat->last_ns.store(monotonic_ns(), std::memory_order_relaxed); });
    spdlog::default_logger()->flush();
    std::fflush(nullptr);
    ::_exit(code);
  }

  spdlog::info("supervisor: control loop is pid {}; motors stopped if it is silent for {:.0f} ms or exits", child,
               cfg.app.control.watchdog_s * 1e3);
  // What this process writes when the loop stalls or dies: the motor board (ALL_LED full off, no chip
  // init) or, for the sim board, zero wheels on the bus. Opened while the child starts.
  zmq::context_t context(1);
  auto options = hardware_options(global);
  options.init = false;
  auto opened = RobotWheels::open(cfg, options, context);
  if (!opened) {  // no way to stop the motors from here: do not let the loop drive them
    spdlog::error("supervisor: {}", opened.error().message);
    ::kill(child, SIGKILL);
    ::waitpid(child, nullptr, 0);
    return kExitFailed;
  }
  RobotWheels& stop_path = *opened.value();
  auto stop_motors = [&](const char* why) {
    const auto r = stop_path.stop();
    if (r.ok()) {
      spdlog::warn("supervisor: {}: motors stopped", why);
    } else {
      spdlog::error("supervisor: {}: stopping the motors failed: {}", why, r.error().message);
    }
  };
  const auto limit_ns = static_cast<std::int64_t>(cfg.app.control.watchdog_s * 1e9);
  bool ready = false;
  std::int64_t last_notify_ns = 0;
  std::optional<std::int64_t> term_sent_ns;
  for (;;) {
    int status = 0;
    const pid_t r = ::waitpid(child, &status, WNOHANG);
    if (r == child) {
      const int code = exit_status(status);
      if (code != kExitOk)
        stop_motors(fmt::format("control loop exited with status {}", code).c_str());
      else
        (void)stop_path.stop();  // it stopped them itself; once more costs nothing
      (void)sd_notify("STOPPING=1");
      return code;
    }
    const std::int64_t now = monotonic_ns();
    if (stop_requested() && !term_sent_ns) {  // SIGTERM/SIGINT: the loop stops the motors and exits
      ::kill(child, SIGTERM);
      term_sent_ns = now;
    }
    const std::int64_t last = heartbeat->last_ns.load(std::memory_order_relaxed);
    const bool silent = last != 0 && now - last > limit_ns;
    const bool term_overdue = term_sent_ns && now - *term_sent_ns > 3'000'000'000;
    if (silent || term_overdue) {
      // Hung (SIGSTOP, a stuck thread, a loop that ended without exiting): kill it so it can never write
      // again, then stop the motors. Written again once it is gone, in case it wrote in between.
      ::kill(child, SIGKILL);
      const std::string why = silent
                                  ? fmt::format("control loop silent for {:.0f} ms (limit {:.0f} ms): killed",
                                                static_cast<double>(now - last) / 1e6, cfg.app.control.watchdog_s * 1e3)
                                  : std::string("control loop did not exit 3 s after SIGTERM: killed");
      stop_motors(why.c_str());
      ::waitpid(child, nullptr, 0);
      (void)stop_path.stop();
      (void)sd_notify("STOPPING=1");
      return kExitFailed;
    }
    if (last != 0 && !ready) {
      (void)sd_notify("READY=1");
      ready = true;
    }
    if (ready && now - last_notify_ns > 50'000'000) {  // the loop is alive: tell systemd's watchdog
      (void)sd_notify("WATCHDOG=1");
      last_notify_ns = now;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

}  // namespace jetswarm::fw
