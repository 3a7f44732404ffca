// The page's files (dashboard/web/), compiled into the binary by embed_assets.cmake.
#pragma once

#include <cstdint>
#include <span>
#include <string_view>

namespace jetswarm::dashboard {

struct Asset {
  std::string_view path;  // "/index.html", "/app.js", ...
  std::string_view content_type;
  std::span<const std::uint8_t> data;
};

std::span<const Asset> assets();

}  // namespace jetswarm::dashboard
