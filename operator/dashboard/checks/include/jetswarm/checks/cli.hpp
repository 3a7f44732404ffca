// Command-line checks shared by the operator tools (swarmctl, swarm-dashboard): CLI11's Range lets
// NaN through (every comparison with it is false), so number options use finite_in.
#pragma once

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdlib>
#include <string>
#include <string_view>
#include <vector>

#include "jetswarm/bus/endpoint.hpp"

namespace jetswarm::checks {

inline std::string interval_text(double lo, double hi, bool lo_open) {
  return std::string(lo_open ? "(" : "[") + CLI::detail::to_string(lo) + ", " + CLI::detail::to_string(hi) + "]";
}

/// The option's value must be a finite number within [lo, hi] (open at lo when lo_open).
inline CLI::Validator finite_in(double lo, double hi, bool lo_open = false) {
  return CLI::Validator(
      [=](std::string& text) -> std::string {
        char* end = nullptr;
        const double v = std::strtod(text.c_str(), &end);
        if (end == text.c_str() || *end != '\0') return "'" + text + "' is not a number";
        const bool in = std::isfinite(v) && (lo_open ? v > lo : v >= lo) && v <= hi;
        if (!in) return "'" + text + "' is not in " + interval_text(lo, hi, lo_open);
        return {};
      },
      interval_text(lo, hi, lo_open));
}

/// A broker endpoint list (--frontend, --backend): refused at parse time naming the form expected, tcp://HOST:PORT.
inline CLI::Validator endpoints() {
  return CLI::Validator([](std::string& text) -> std::string { return bus::refuse_endpoints(text).value_or(""); },
                        "tcp://HOST:PORT[,...]");
}

/// The option's value must be one of `names` (what the robots know: presets, modes); the refusal lists them.
inline CLI::Validator one_of(const std::string& what, std::vector<std::string> names) {
  std::string known;
  for (const auto& n : names) known += (known.empty() ? "" : ", ") + n;
  return CLI::Validator(
      [what, names = std::move(names), known](std::string& text) -> std::string {
        for (const auto& n : names)
          if (n == text) return {};
        return "unknown " + what + " '" + text + "' (known: " + known + ")";
      },
      what);
}

}  // namespace jetswarm::checks
