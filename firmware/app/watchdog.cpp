#include "jetswarm/fw/watchdog.hpp"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdlib>

#include "jetswarm/time.hpp"

namespace jetswarm::fw {

jetswarm::Result<> GuardedDrive::set(double left_mps, double right_mps) {
  std::lock_guard<std::mutex> lock(mutex_);
  return drive_.set_wheel_speeds(left_mps, right_mps);
}

jetswarm::Result<> GuardedDrive::stop() {
  std::lock_guard<std::mutex> lock(mutex_);
  return drive_.stop();
}

Watchdog::Watchdog(GuardedDrive& drive, double limit_s)
    : drive_(drive), limit_s_(limit_s), last_kick_s_(monotonic_s()), thread_([this] { run(); }) {}

Watchdog::~Watchdog() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    done_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

void Watchdog::kick() { last_kick_s_.store(monotonic_s()); }

void Watchdog::run() {
  std::unique_lock<std::mutex> lock(mutex_);
  bool tripped = false;
  while (!done_) {
    cv_.wait_for(lock, std::chrono::milliseconds(20));
    const double silent_s = monotonic_s() - last_kick_s_.load();
    if (silent_s > limit_s_ && !tripped) {
      spdlog::error("watchdog: control loop silent for {:.0f} ms: motors stopped", silent_s * 1e3);
      (void)drive_.stop();
      tripped = true;
      ++trips_;
    } else if (silent_s <= limit_s_) {
      tripped = false;
    }
  }
}

namespace {

GuardedDrive* g_terminate_drive = nullptr;

}  // namespace

StopOnTerminate::StopOnTerminate(GuardedDrive& drive) {
  g_terminate_drive = &drive;
  previous_ = std::set_terminate([] {
    if (g_terminate_drive != nullptr) (void)g_terminate_drive->stop();
    std::abort();
  });
}

StopOnTerminate::~StopOnTerminate() {
  std::set_terminate(previous_);
  g_terminate_drive = nullptr;
}

}  // namespace jetswarm::fw
