// The exit statuses of every jetswarm binary: the same status for the same fault in each of them.
#pragma once

namespace jetswarm {

constexpr int kExitOk = 0;
constexpr int kExitFailed = 1;         // at run time: hardware, I2C, the network, a file not written, not confirmed
constexpr int kExitBadInput = 2;       // bad arguments, config or scenario file (any command-line parse error)
constexpr int kExitInterrupted = 130;  // SIGINT / SIGTERM ended a command before its end (motors stopped)

}  // namespace jetswarm
