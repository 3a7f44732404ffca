// HighGUI windows for `tune` and `--show`, opened only where a display is (an uncaught cv::Exception
// from a backend that cannot reach one would abort the program without a word of ours).
#pragma once

#include <string>

#include "jetswarm/result.hpp"

namespace jetswarm::vision {

/// Opens a HighGUI window named `name`, or says why it cannot: no DISPLAY or WAYLAND_DISPLAY in the
/// environment, or a display that cannot be reached (tried first in a child process, since the Qt
/// backend aborts on it). `what` names the command in the message. Call it before starting threads.
Result<> open_window(const std::string& name, const std::string& what);

}  // namespace jetswarm::vision
