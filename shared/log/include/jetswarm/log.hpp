// Logging setup shared by every binary (spdlog).
#pragma once

#include <spdlog/spdlog.h>

#include <string>

namespace jetswarm {

/// Sets the default logger's name, pattern and level ("trace".."off"). Returns false for an unknown level.
bool setup_logging(const std::string& program, const std::string& level = "info");

}  // namespace jetswarm
