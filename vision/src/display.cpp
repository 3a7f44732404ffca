#include "display.hpp"

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdlib>
#include <opencv2/highgui.hpp>
#include <thread>

namespace jetswarm::vision {

namespace {

bool set(const char* name) {
  const char* v = std::getenv(name);
  return v != nullptr && *v != '\0';
}

// HighGUI's Qt backend ends the process (qFatal: SIGABRT) when it cannot reach the display named, so
// the first window is tried in a child: its death is our message instead of ours.
bool window_opens_in_child(const std::string& name) {
  const pid_t child = fork();
  if (child < 0) return true;  // cannot probe: let the real attempt speak
  if (child == 0) {
    const rlimit no_core{0, 0};
    setrlimit(RLIMIT_CORE, &no_core);  // an abort here is the expected answer, not a crash to keep
    try {
      cv::namedWindow(name, cv::WINDOW_NORMAL);
      cv::destroyAllWindows();
    } catch (...) {
      _exit(1);
    }
    _exit(0);
  }
  int status = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (waitpid(child, &status, WNOHANG) == 0) {
    if (std::chrono::steady_clock::now() > deadline) {
      kill(child, SIGKILL);
      waitpid(child, &status, 0);
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return WIFEXITED(status) && WEXITSTATUS(status) == 0;
}

}  // namespace

Result<> open_window(const std::string& name, const std::string& what) {
  if (!set("DISPLAY") && !set("WAYLAND_DISPLAY"))
    return Result<>::failure(what +
                             " needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is set (run it on the camera "
                             "PC's desktop, or through ssh -X)");
  const std::string named = set("DISPLAY") ? std::string("DISPLAY=") + std::getenv("DISPLAY")
                                           : std::string("WAYLAND_DISPLAY=") + std::getenv("WAYLAND_DISPLAY");
  if (!window_opens_in_child(name))
    return Result<>::failure(what + " cannot open a window on " + named +
                             " (no display server there, or it refused the connection)");
  try {
    cv::namedWindow(name, cv::WINDOW_NORMAL);
  } catch (const cv::Exception& e) {
    return Result<>::failure(what + " cannot open a window on " + named + " (" + e.what() + ")");
  }
  return {};
}

}  // namespace jetswarm::vision
