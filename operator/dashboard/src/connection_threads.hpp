// A thread per job, made on demand (up to a maximum), for jobs that may block for seconds (an HTTP
// connection reading a slow client). enqueue() never waits for a thread to be made: a spawner thread
// makes them, so the caller (the door's accept loop) cannot be held up by thread creation, which cost
// about 2 ms a thread on a loaded 2-core machine (a burst of 500 connections: 1 s).
#pragma once

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>

namespace jetswarm::dashboard {

class ConnectionThreads {
 public:
  /// `kept` threads are made now and never end (a lane that must answer at once); the others end
  /// after 5 idle seconds. Each runs at `nice` (0: the process's own; higher: yields the CPU to it).
  ConnectionThreads(std::size_t max_threads, std::size_t kept, int nice = 0);
  ~ConnectionThreads();
  ConnectionThreads(const ConnectionThreads&) = delete;
  ConnectionThreads& operator=(const ConnectionThreads&) = delete;

  void enqueue(std::function<void()> job);
  /// Runs the jobs still queued, then waits for every thread to end.
  void shutdown();

 private:
  static void* run(void* self);
  bool start_thread();
  void spawn_loop();
  void work();
  bool wanted() const;  // a job waits with no thread idle or starting for it

  const std::size_t max_threads_;
  const std::size_t kept_;
  const int nice_;
  std::mutex mutex_;
  std::condition_variable jobs_ready_;
  std::condition_variable spawn_;
  std::condition_variable done_;
  std::deque<std::function<void()>> jobs_;
  std::size_t threads_ = 0;
  std::size_t idle_ = 0;
  std::size_t starting_ = 0;  // made, not yet looking for a job
  bool stopping_ = false;
  std::thread spawner_;
};

}  // namespace jetswarm::dashboard
