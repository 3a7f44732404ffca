// The syntax of a client's broker endpoints (every --frontend / --backend and the config keys behind them),
// checked before ZeroMQ sees them: its own error for `localhost:5555` is "Invalid argument".
#pragma once

#include <optional>
#include <string>
#include <string_view>

namespace jetswarm::bus {

/// Why `list` (one endpoint, or several comma-separated) is not something a client can connect to, naming the
/// form expected (tcp://HOST:PORT); nullopt when every item is tcp://HOST:PORT, ipc://PATH or inproc://NAME.
std::optional<std::string> refuse_endpoints(std::string_view list);

}  // namespace jetswarm::bus
