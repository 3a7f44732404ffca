// The run loop's own stops: every motor call through one lock, a watchdog thread for a silent loop, and
// std::terminate. (A hung or killed process is the supervisor's: supervise.hpp.)
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <mutex>
#include <thread>

#include "jetswarm/drivers/wheel_drive.hpp"

namespace jetswarm::fw {

/// Serialises every motor call between the loop and the watchdog, and stops on every way out.
class GuardedDrive {
 public:
  explicit GuardedDrive(drivers::WheelDrive& drive) : drive_(drive) {}
  ~GuardedDrive() { (void)stop(); }
  GuardedDrive(const GuardedDrive&) = delete;
  GuardedDrive& operator=(const GuardedDrive&) = delete;
  jetswarm::Result<> set(double left_mps, double right_mps);
  jetswarm::Result<> stop();

 private:
  drivers::WheelDrive& drive_;
  std::mutex mutex_;
};

/// A thread that stops the wheels when the loop has not kicked it for `limit_s` (a hung loop must not leave
/// them running); once per silence, logged.
class Watchdog {
 public:
  Watchdog(GuardedDrive& drive, double limit_s);
  ~Watchdog();
  Watchdog(const Watchdog&) = delete;
  Watchdog& operator=(const Watchdog&) = delete;
  void kick();
  std::uint64_t trips() const { return trips_.load(); }

 private:
  void run();
  GuardedDrive& drive_;
  double limit_s_;
  std::atomic<double> last_kick_s_;
  std::atomic<std::uint64_t> trips_{0};
  std::mutex mutex_;
  std::condition_variable cv_;
  bool done_ = false;
  std::thread thread_;
};

/// While it lives, std::terminate stops `drive` before it aborts; the previous handler comes back after.
class StopOnTerminate {
 public:
  explicit StopOnTerminate(GuardedDrive& drive);
  ~StopOnTerminate();
  StopOnTerminate(const StopOnTerminate&) = delete;
  StopOnTerminate& operator=(const StopOnTerminate&) = delete;

 private:
  std::terminate_handler previous_;
};

}  // namespace jetswarm::fw
