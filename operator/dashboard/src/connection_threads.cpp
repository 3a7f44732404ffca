#include "connection_threads.hpp"

#include <pthread.h>
#include <spdlog/spdlog.h>
#include <sys/resource.h>
#include <unistd.h>

#include <chrono>

namespace jetswarm::dashboard {

ConnectionThreads::ConnectionThreads(std::size_t max_threads, std::size_t kept, int nice)
    : max_threads_(std::max(max_threads, kept)), kept_(kept), nice_(nice) {
  std::unique_lock lock(mutex_);
  for (std::size_t i = 0; i < kept_; ++i) {
    ++threads_;
    ++starting_;
    if (!start_thread()) {
      --threads_;
      --starting_;
    }
  }
  lock.unlock();
  spawner_ = std::thread([this] { spawn_loop(); });
}

ConnectionThreads::~ConnectionThreads() { shutdown(); }

void ConnectionThreads::enqueue(std::function<void()> job) {
  std::lock_guard lock(mutex_);
  jobs_.push_back(std::move(job));
  if (jobs_.size() <= idle_) {
    jobs_ready_.notify_one();
  } else {
    spawn_.notify_one();
  }
}

void ConnectionThreads::shutdown() {
  std::unique_lock lock(mutex_);
  if (!stopping_) {
    stopping_ = true;
    jobs_ready_.notify_all();
    spawn_.notify_all();
  }
  lock.unlock();
  if (spawner_.joinable()) spawner_.join();
  lock.lock();
  done_.wait(lock, [this] { return threads_ == 0; });
}

bool ConnectionThreads::wanted() const { return jobs_.size() > idle_ + starting_ && threads_ < max_threads_; }

void ConnectionThreads::spawn_loop() {
  std::unique_lock lock(mutex_);
  for (;;) {
    spawn_.wait(lock, [this] { return stopping_ || wanted(); });
    // At shutdown, threads still drain the queue: a job holds a connection that must be closed.
    if (stopping_ && (jobs_.empty() || threads_ > 0)) break;
    ++threads_;
    ++starting_;
    lock.unlock();
    const bool started = start_thread();
    lock.lock();
    if (started) continue;
    --threads_;
    --starting_;
    spdlog::error("cannot start a connection thread: {} connections wait", jobs_.size());
    spawn_.wait_for(lock, std::chrono::milliseconds(50));  // not a hot loop while out of threads
  }
}

bool ConnectionThreads::start_thread() {
  pthread_attr_t attr;
  pthread_attr_init(&attr);
  pthread_attr_setstacksize(&attr, 1024 * 1024);  // httplib's buffers and std::regex: well within 1 MiB
  pthread_attr_setdetachstate(&attr, PTHREAD_CREATE_DETACHED);
  pthread_t thread;
  const bool ok = pthread_create(&thread, &attr, &ConnectionThreads::run, this) == 0;
  pthread_attr_destroy(&attr);
  return ok;
}

void* ConnectionThreads::run(void* self) {
  static_cast<ConnectionThreads*>(self)->work();
  return nullptr;
}

void ConnectionThreads::work() {
  // Linux's nice is per thread; raising it needs no privilege.
  if (nice_ != 0 && setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), nice_) != 0)
    spdlog::debug("cannot set a connection thread's nice to {}", nice_);
  std::unique_lock lock(mutex_);
  --starting_;
  for (;;) {
    if (jobs_.empty()) {
      ++idle_;
      const bool kept = threads_ <= kept_;
      const auto woken = [this] { return !jobs_.empty() || stopping_; };
      const bool got =
          kept ? (jobs_ready_.wait(lock, woken), true) : jobs_ready_.wait_for(lock, std::chrono::seconds(5), woken);
      --idle_;
      if (!got || jobs_.empty()) break;  // idle for 5 s, or stopping with nothing left
    }
    auto job = std::move(jobs_.front());
    jobs_.pop_front();
    lock.unlock();
    job();
    lock.lock();
  }
  if (--threads_ == 0) done_.notify_all();
}

}  // namespace jetswarm::dashboard
